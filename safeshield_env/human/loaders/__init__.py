"""Human-motion loaders: [`load_motion`][safeshield_env.human.loaders.load_motion] turns a spec into
a [`HumanMotion`][safeshield_env.human.loaders.HumanMotion].

Specs
-----
``"deepmimic:<clip>"``
    A DeepMimic humanoid clip from the pybullet wheel (``DEEPMIMIC_CLIPS``).
``"embedded:<name>"``
    A recording shipped inside the package (``EMBEDDED_MOTIONS``; licence beside it in
    ``safeshield_env/human/data/``), loaded like the file it is.
``*.csv``
    A Vicon Nexus global-segment CSV export.
``*.bvh``
    A BVH file (forward kinematics).
``*.npz``
    Array ``t`` plus one ``(T, 3)`` array per keypoint, taken as world coordinates unchanged.

Every source but ``.npz`` is returned in the human frame
(``safeshield_env.human.motion.canonicalize``) with keypoints ``left_/right_{shoulder,
elbow,wrist}`` plus ``pelvis``, ``neck``, ``head``. Recorded motions (Vicon ``.csv``, ``.bvh``)
are cleaned of marker glitches and low-passed (``safeshield_env.human.loaders.cleaning``,
on by default, ``cleaning=None`` switches it off); DeepMimic clips (already smooth, and looping)
and ``.npz`` motions (scripted, taken as given) are never changed. Any defect raises
[`MotionFileError`][safeshield_env.errors.MotionFileError] naming the file or spec and the field or
line.
"""

from __future__ import annotations

import hashlib
import logging
from collections import OrderedDict
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np

from safeshield_env.errors import MotionFileError
from safeshield_env.human.loaders.bvh import load_bvh
from safeshield_env.human.loaders.cleaning import (
    CleaningReport,
    HumanFilterConfig,
    clean_keypoints,
    clean_motion,
)
from safeshield_env.human.loaders.deepmimic import CLIPS as DEEPMIMIC_CLIPS
from safeshield_env.human.loaders.deepmimic import URDF_SCALE as DEEPMIMIC_URDF_SCALE
from safeshield_env.human.loaders.deepmimic import load_deepmimic
from safeshield_env.human.loaders.npz import load_npz
from safeshield_env.human.loaders.vicon import load_vicon_csv
from safeshield_env.human.motion import HumanMotion, canonicalize

__all__ = [
    "DEEPMIMIC_CLIPS",
    "DEEPMIMIC_URDF_SCALE",
    "DEFAULT_CLEANING",
    "EMBEDDED_MOTIONS",
    "SUFFIXES",
    "CleaningReport",
    "HumanFilterConfig",
    "clean_motion",
    "load_motion",
    "load_motion_with_report",
]

_log = logging.getLogger(__name__)

DEEPMIMIC_PREFIX = "deepmimic:"
EMBEDDED_PREFIX = "embedded:"
#: Recordings shipped in the package: name -> file in ``safeshield_env/human/data``.
EMBEDDED_MOTIONS: dict[str, str] = {"cmu_62_07": "cmu_62_07.bvh"}
#: File suffixes ``load_motion`` understands.
SUFFIXES: tuple[str, ...] = (".csv", ".bvh", ".npz")
#: How ``load_motion`` cleans recorded (Vicon, BVH) motions unless told otherwise.
DEFAULT_CLEANING = HumanFilterConfig()

_Raw = tuple[np.ndarray, dict[str, np.ndarray], float | None]


def _decode(data: bytes, where: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MotionFileError(f"{where}: not UTF-8 text (byte {exc.start})") from None


def _csv(where: str, data: bytes) -> _Raw:
    t, kps = load_vicon_csv(Path(where), _decode(data, where))
    return t, kps, None


def _bvh(where: str, data: bytes) -> _Raw:
    return load_bvh(where, _decode(data, where))


_PARSERS: dict[str, Callable[[str, bytes], _Raw]] = {".csv": _csv, ".bvh": _bvh}


_CacheKey = tuple[str, str, str, HumanFilterConfig | None]
_Loaded = tuple[HumanMotion, CleaningReport | None]
_CACHE: OrderedDict[_CacheKey, _Loaded] = OrderedDict()
_CACHE_SIZE = 32


def _parse_cached(
    suffix: str, where: str, data: bytes, cleaning: HumanFilterConfig | None
) -> _Loaded:
    # Every env made in a process loads its human again: parse and clean each file content
    # once. Keyed on a content hash (and the cleaning), so an edited file is parsed again;
    # failures are never cached.
    key = (suffix, where, hashlib.blake2b(data, digest_size=16).hexdigest(), cleaning)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    t, kps, ground = _PARSERS[suffix](where, data)
    # Clean before filling lost samples (a glitch may run into a gap) and before the change to
    # the human frame (taken from the first frame, which may be a glitch).
    t, kps, report = clean_keypoints(t, kps, cleaning, where)
    if report is not None and report.total_rejected:
        _log.info("%s: %d glitch samples rejected %s", where, report.total_rejected,
                  {k: n for k, n in report.rejected.items() if n})  # fmt: skip
    motion = canonicalize(HumanMotion(t=t, keypoints=kps, source=where), ground=ground)
    for a in (motion.t, *motion.keypoints.values()):
        a.setflags(write=False)
    _CACHE[key] = (motion, report)
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return motion, report


def _fresh(motion: HumanMotion, source: str) -> HumanMotion:
    return HumanMotion(
        t=motion.t.copy(),
        keypoints={k: a.copy() for k, a in motion.keypoints.items()},
        source=source,
        loop=motion.loop,
    )


def _load_deepmimic(spec: str) -> HumanMotion:
    clip = spec[len(DEEPMIMIC_PREFIX) :].strip()
    t, kps, loop = load_deepmimic(clip)
    # The clips' floor is y = 0, i.e. z = 0 after the loader's y-up -> z-up turn.
    raw = HumanMotion(t=t, keypoints=kps, source=spec, loop=loop)
    return canonicalize(raw, ground=0.0)


def _embedded(spec: str) -> Path:
    """The file of an ``embedded:<name>`` spec (other strings: the path they name)."""
    if not spec.strip().lower().startswith(EMBEDDED_PREFIX):
        return Path(spec)
    name = spec.strip()[len(EMBEDDED_PREFIX) :].strip()
    if name not in EMBEDDED_MOTIONS:
        raise MotionFileError(f"{spec}: unknown embedded motion; known: {sorted(EMBEDDED_MOTIONS)}")
    return Path(str(resources.files("safeshield_env.human") / "data" / EMBEDDED_MOTIONS[name]))


def load_motion(
    spec: str | Path, cleaning: HumanFilterConfig | None = DEFAULT_CLEANING
) -> HumanMotion:
    """Load a human motion.

    Parameters
    ----------
    spec : str or Path
        ``"deepmimic:<clip>"``, ``"embedded:<name>"`` or a path ending in ``.csv`` (Vicon),
        ``.bvh`` or ``.npz``.
    cleaning : HumanFilterConfig or None
        Glitch rejection and low-pass of Vicon and BVH motions (``DEFAULT_CLEANING``);
        ``None``: as recorded (lost Vicon samples are still filled). Ignored for DeepMimic
        clips and ``.npz`` files.

    Returns
    -------
    HumanMotion
        In the human frame (metres, z up, floor z = 0, pelvis over the origin and facing +x at
        the first frame), except ``.npz`` motions, which are returned as stored.

    Raises
    ------
    MotionFileError
        Unknown clip, missing or unreadable file, unsupported suffix, malformed contents.
    """
    return load_motion_with_report(spec, cleaning)[0]


def load_motion_with_report(
    spec: str | Path, cleaning: HumanFilterConfig | None = DEFAULT_CLEANING
) -> tuple[HumanMotion, CleaningReport | None]:
    """[`load_motion`][safeshield_env.human.loaders.load_motion] and what the cleaning changed
    (``None`` if nothing was cleaned)."""
    if isinstance(spec, str) and spec.strip().lower().startswith(DEEPMIMIC_PREFIX):
        return _load_deepmimic(spec.strip()), None
    path = _embedded(spec) if isinstance(spec, str) else Path(spec)
    where = str(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise MotionFileError(
            f"{where}: unsupported motion source; expected '{DEEPMIMIC_PREFIX}<clip>' "
            f"(clips: {list(DEEPMIMIC_CLIPS)}) or a file ending in {list(SUFFIXES)}"
        )
    if not path.exists():
        raise MotionFileError(f"{where}: motion file does not exist")
    if not path.is_file():
        raise MotionFileError(f"{where}: not a regular file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MotionFileError(f"{where}: cannot read: {exc.strerror}") from None
    if suffix == ".npz":
        t, kps = load_npz(where, data)
        return HumanMotion(t=t, keypoints=kps, source=where), None
    motion, report = _parse_cached(suffix, where, data, cleaning)
    return _fresh(motion, where), report

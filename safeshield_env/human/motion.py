"""Human motion: sample times and named 3-D keypoints, canonical frame, placement in the world.

Loaders (``safeshield_env.human.loaders``) return motions in the *human frame*: metres, z up,
ground at z = 0, pelvis at the horizontal origin at the first frame, facing +x. They name the
keypoints ``left_/right_{shoulder,elbow,wrist}`` plus ``head``, ``neck``, ``pelvis`` where present.
``place`` puts such a motion into the world (offset, yaw, time offset, speed, loop) and renames
the tracked arm to ``shoulder, elbow, wrist`` and the other arm to ``other_*``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from safeshield_env.config import require
from safeshield_env.contracts import MotionSource, RobotView
from safeshield_env.errors import MotionFileError
from safeshield_env.jit import jit

#: The tracked arm, as the shield and the observation see it.
ARM: tuple[str, ...] = ("shoulder", "elbow", "wrist")
#: The untracked arm after placement.
OTHER_ARM: tuple[str, ...] = ("other_shoulder", "other_elbow", "other_wrist")
#: Trunk and head keypoints (whole-body model).
TRUNK: tuple[str, ...] = ("pelvis", "neck", "head")
#: Every keypoint name a placed motion may carry, in the sensor's order.
KEYPOINTS: tuple[str, ...] = ARM + OTHER_ARM + TRUNK
#: Names loaders emit for the two arms.
SIDES = ("left", "right")
JOINTS = ("shoulder", "elbow", "wrist")
_JOINT_CLASS = {
    "wrist": "hand",
    "elbow": "elbow",
    "shoulder": "shoulder",
    "pelvis": "trunk",
    "neck": "trunk",
    "head": "head",
}


#: Separator of a person's namespace in a scene's keypoint names: person 0 keeps the canonical
#: names (``wrist``), person ``i > 0`` is ``p{i}/wrist`` (``safeshield_env.human.scene``).
PERSON_SEP = "/"


def person_prefix(index: int) -> str:
    """The keypoint-name prefix of person ``index`` of a scene (``""`` for person 0)."""
    return "" if index == 0 else f"p{index}{PERSON_SEP}"


def split_person(name: str) -> tuple[str, str]:
    """``(prefix, name within the person)``: ``"p1/wrist"`` -> ``("p1/", "wrist")``."""
    head, sep, tail = name.rpartition(PERSON_SEP)
    return (head + sep, tail) if sep else ("", name)


def person_prefixes(names: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The person prefixes present in keypoint ``names``, person 0 (``""``) first."""
    found = {split_person(n)[0] for n in names}
    return tuple(sorted(found, key=lambda p: (p != "", len(p), p)))


def keypoint_class(name: str) -> str | None:
    """Bound class of a keypoint name, placed (``wrist``, ``other_elbow``, ``p1/wrist``) or as
    loaded (``right_wrist``): hand, elbow, shoulder, trunk (pelvis, neck) or head; None if
    unknown. The human models give their bounds per class, the same for every person."""
    name = split_person(name)[1]
    for prefix in ("other_", "left_", "right_"):
        if name.startswith(prefix):
            name = name[len(prefix) :]
            break
    return _JOINT_CLASS.get(name)


#: Class of every placed keypoint name (``keypoint_class``).
KEYPOINT_CLASS: dict[str, str] = {n: str(keypoint_class(n)) for n in KEYPOINTS}
#: Seconds a looping motion takes to blend from its last frame back to its first.
LOOP_BLEND = 0.5


@dataclass
class HumanMotion(MotionSource):
    """Sampled human motion (a recording: it does not react to the robot).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Strictly increasing sample times in seconds.
    keypoints : dict of str to ndarray, shape (T, 3)
        Keypoint positions in metres.
    source : str
        Where the motion came from (file or spec), for messages.
    loop : bool
        Whether [`positions`][safeshield_env.human.motion.HumanMotion.positions] wraps time around
        the clip's duration.
    """

    t: np.ndarray
    keypoints: dict[str, np.ndarray]
    source: str = "<memory>"
    loop: bool = False

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise MotionFileError(f"{self.source}: 't' must be a 1-D array of >= 2 sample times")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise MotionFileError(f"{self.source}: 't' must be finite and strictly increasing")
        if not self.keypoints:
            raise MotionFileError(f"{self.source}: no keypoints")
        kps = {}
        for name, arr in self.keypoints.items():
            a = np.asarray(arr, dtype=float)
            if a.shape != (t.size, 3):
                raise MotionFileError(
                    f"{self.source}: keypoint {name!r} has shape {a.shape}, expected ({t.size}, 3)"
                )
            if not np.all(np.isfinite(a)):
                raise MotionFileError(f"{self.source}: keypoint {name!r} has NaN/inf samples")
            kps[name] = a
        self.t = t
        self.keypoints = kps

    @property
    def names(self) -> tuple[str, ...]:
        """Keypoint names, canonical ones first in ``KEYPOINTS`` order."""
        keys = tuple(self.keypoints)
        if getattr(self, "_names_for", None) != keys:
            canon = tuple(n for n in KEYPOINTS if n in self.keypoints)
            self._names = canon + tuple(sorted(n for n in self.keypoints if n not in canon))
            self._names_for = keys
        return self._names

    def on_env_reset(self, robot: RobotView, rng: np.random.Generator) -> None:
        """A recording ignores the robot and needs no randomness."""

    @property
    def duration(self) -> float:
        """Length of the clip in seconds."""
        return float(self.t[-1] - self.t[0])

    def _spline(self) -> CubicSpline:
        # C2 interpolation: piecewise-linear playback would have unbounded acceleration at every
        # frame, which no bounded-acceleration human model can enclose.
        if getattr(self, "_spl", None) is None or self._spl_names != self.names:
            stack = np.stack([self.keypoints[n] for n in self.names], axis=1)  # (T, n, 3)
            if self.loop:
                # Close the loop smoothly: a jump from the last frame back to the first would be
                # an unbounded acceleration. A periodic spline through the first frame again,
                # LOOP_BLEND seconds after the last, makes the wrap C2.
                t = np.append(self.t, self.t[-1] + LOOP_BLEND)
                stack = np.concatenate([stack, stack[:1]], axis=0)
                self._spl = CubicSpline(t, stack, axis=0, bc_type="periodic")
            else:
                self._spl = CubicSpline(self.t, stack, axis=0, bc_type="natural")
            self._spl_names = self.names
            self._coefficients = np.ascontiguousarray(
                self._spl.c.reshape(self._spl.c.shape[:2] + (-1,)), dtype=float
            )
            self._span = (float(self.t[0]), float(self.t[-1]))
            self._knots = np.ascontiguousarray(self._spl.x)  # (scipy's x is a property)
        return self._spl

    @property
    def period(self) -> float:
        """Loop period (s): the clip plus the blend back to its first frame."""
        return self.duration + LOOP_BLEND

    def _clip_time(self, time: float) -> float:
        t0 = float(self.t[0])
        if self.loop:
            return t0 + (time - t0) % self.period
        return min(max(time, t0), float(self.t[-1]))

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions ``(len(names), 3)`` at ``time`` (cubic spline; clamped or looped)."""
        p = self._evaluate(np.array([float(time)]))[0]
        if names is None or names == self.names:
            return p
        return p[[self.names.index(n) for n in names]]

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        """Positions ``(len(times), len(self.names), 3)`` at many times in one evaluation."""
        return self._evaluate(np.asarray(times, dtype=float).reshape(-1))

    def _evaluate(self, times: np.ndarray) -> np.ndarray:
        """The spline at env ``times`` (1-D), clamped to the clip or looped: bit for bit what
        ``CubicSpline.__call__`` gives at ``_clip_time`` (the periodic spline's own wrap
        included), compiled (``_spline_values``): scipy's and numpy's per-call overheads,
        ~10 us, were paid several times per control step (the body's poses, every sensor
        sample)."""
        self._spline()
        t0, t1 = self._span
        out = _spline_values(self._knots, self._coefficients, times, t0, t1, self.period, self.loop)
        return out.reshape((len(times), -1, 3))

    def derivatives_many(self, times: np.ndarray, nu: int) -> np.ndarray:
        """Time derivative ``nu`` (1: velocity, 2: acceleration) of the played-back trajectory.

        The derivative of
        [`positions_many`][safeshield_env.human.motion.HumanMotion.positions_many]'s spline, shape
        ``(len(times), len(self.names), 3)``; times wrap as there when looping, and outside a
        non-looping clip (where playback holds the end frame) it is zero.
        """
        times = np.asarray(times, dtype=float)
        t0 = float(self.t[0])
        if self.loop:
            return self._spline()(t0 + (times - t0) % self.period, nu)
        out = self._spline()(np.clip(times, t0, float(self.t[-1])), nu)
        out[(times < t0) | (times > self.t[-1])] = 0.0
        return out

    def max_acceleration(self) -> dict[str, float]:
        """Largest acceleration magnitude (m/s^2) of each keypoint's interpolated trajectory."""
        t1 = self.t[0] + (self.period if self.loop else self.duration)
        tt = np.linspace(self.t[0], t1, max(4 * self.t.size, 200))
        acc = np.linalg.norm(self._spline()(tt, 2), axis=-1).max(axis=0)
        return {n: float(a) for n, a in zip(self.names, acc)}


@jit
def _spline_values(x, c, times, t0, t1, period, loop):
    """Piecewise polynomial ``c`` (``(k, m, D)``, highest power first) on breakpoints ``x``
    at env ``times``: ``(len(times), D)``. Each time is first clamped to ``[t0, t1]``, or
    looped (``t0 + (t - t0) % period``, then ``CubicSpline``'s periodic wrap onto ``x``), as
    ``HumanMotion._clip_time`` and scipy do. The operations and their order are scipy's
    ``PPoly`` evaluation (``_ppoly.evaluate``): the interval ``x[i] <= t < x[i + 1]`` (the
    last one at ``t = x[-1]``), then ``sum c[k - 1 - j] * s**j`` accumulated from the
    constant term up, ``s**j`` by repeated multiplication."""
    n_t, k, d = times.shape[0], c.shape[0], c.shape[2]
    last = x.shape[0] - 2
    out = np.empty((n_t, d))
    for n in range(n_t):
        t = times[n]
        if loop:
            t = t0 + (t - t0) % period
            t = x[0] + (t - x[0]) % (x[last + 1] - x[0])
        else:
            t = min(max(t, t0), t1)
        i = min(max(np.searchsorted(x, t, side="right") - 1, 0), last)
        s = t - x[i]
        for j in range(d):
            res = 0.0
            z = 1.0
            for p in range(k):
                res = res + c[k - p - 1, i, j] * z
                if p < k - 1:
                    z *= s
            out[n, j] = res
    return out


@dataclass(frozen=True)
class HumanPlacement:
    """Where and how a motion is played back in the world.

    Attributes
    ----------
    offset : (x, y, z)
        World position of the human frame's origin (pelvis on the floor at the first frame), m.
    yaw_deg : float
        Rotation of the human frame about world z; 180 makes a +x-facing human face -x.
    arm : {"right", "left"}
        The tracked arm (renamed ``shoulder, elbow, wrist``).
    time_offset : float
        Clip time (s) at env time 0.
    speed : float
        Playback speed factor (> 0).
    loop : bool
        Whether playback wraps around at the end of the clip.
    root_motion : bool
        Keep the pelvis's horizontal travel. ``False`` plays the clip *in place* (the body moves
        about a pelvis held at its first-frame position), for clips that walk or step forward
        (``deepmimic:punch`` steps about 1.2 m) but should act at one spot, and so that a loop
        does not pull the whole body back across the room.
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    arm: str = "right"
    time_offset: float = 0.0
    speed: float = 1.0
    loop: bool = True
    root_motion: bool = True

    def __post_init__(self) -> None:
        require(self.arm in SIDES, "arm", f"must be 'left' or 'right', got {self.arm!r}")
        require(self.speed > 0, "speed", f"must be > 0, got {self.speed}")
        require(all(np.isfinite(self.offset)), "offset", "must be finite")
        require(np.isfinite(self.yaw_deg), "yaw_deg", "must be finite")
        require(self.time_offset >= 0, "time_offset", f"must be >= 0, got {self.time_offset}")


@dataclass(frozen=True)
class PlacementJitter:
    """Random variation of a [`HumanPlacement`][safeshield_env.human.motion.HumanPlacement]: a
    uniform shift of the human's position in x and y and a uniform later start in the clip. The one
    definition of the concept: the env jitters at every reset (``human_jitter``), the experiments
    once per seed.

    Attributes
    ----------
    offset_xy : float
        Half-width (m) of the uniform shift of the human's position in x and y.
    time_offset : float
        Upper end (s) of the uniform clip time offset added to the placement's.
    """

    offset_xy: float = 0.1
    time_offset: float = 1.0

    def __post_init__(self) -> None:
        require(self.offset_xy >= 0, "offset_xy", f"must be >= 0, got {self.offset_xy}")
        require(self.time_offset >= 0, "time_offset", f"must be >= 0, got {self.time_offset}")

    def apply(self, placement: HumanPlacement, rng: np.random.Generator) -> HumanPlacement:
        """``placement`` shifted by one draw from ``rng`` (x and y offset first, then time)."""
        off = np.asarray(placement.offset, dtype=float).copy()
        off[:2] += rng.uniform(-self.offset_xy, self.offset_xy, 2)
        start = float(placement.time_offset) + float(rng.uniform(0.0, self.time_offset))
        return dataclasses.replace(placement, offset=tuple(off.tolist()), time_offset=start)


def rename_arms(keypoints: dict[str, np.ndarray], arm: str) -> dict[str, np.ndarray]:
    """Rename ``{arm}_*`` to the tracked-arm names and the other side to ``other_*``."""
    if all(n in keypoints for n in ARM):
        return dict(keypoints)  # already canonical (e.g. a scripted .npz)
    other = "left" if arm == "right" else "right"
    out = {}
    for name, arr in keypoints.items():
        side, _, joint = name.partition("_")
        if side == arm and joint in JOINTS:
            out[joint] = arr
        elif side == other and joint in JOINTS:
            out[f"other_{joint}"] = arr
        else:
            out[name] = arr
    return out


def canonicalize(motion: HumanMotion, ground: float | None = None) -> HumanMotion:
    """Bring a loader's raw motion (metres, z up) to the human frame.

    Pelvis (or the keypoints' mean) at the horizontal origin at the first frame, facing +x (from
    the shoulders' left-right vector at the first frame), ground at z = 0.

    Parameters
    ----------
    motion : HumanMotion
        Raw motion in metres, z up.
    ground : float, optional
        Raw z of the floor, when the loader knows it (clip data with a floor, or feet). Without
        it the floor is put 0.95 m below the first-frame pelvis (a standing person), or at the
        lowest keypoint when there is no pelvis.
    """
    kp = motion.keypoints
    root_name = "pelvis" if "pelvis" in kp else None
    root0 = kp[root_name][0] if root_name else np.mean([a[0] for a in kp.values()], axis=0)
    ls, rs = kp.get("left_shoulder"), kp.get("right_shoulder")
    yaw = 0.0
    if ls is not None and rs is not None:
        lr = ls[0] - rs[0]
        facing = np.cross(lr, [0.0, 0.0, 1.0])
        if np.linalg.norm(facing[:2]) > 1e-9:
            yaw = -float(np.arctan2(facing[1], facing[0]))
    rot = _rot_z(yaw)
    if ground is None:
        zmin = min(float(a[:, 2].min()) for a in kp.values())
        # Feet are rarely among the keypoints: put the pelvis at a typical standing height
        # instead of the lowest keypoint when the pelvis exists.
        ground = float(kp[root_name][0, 2]) - 0.95 if root_name else zmin
    shift = np.array([root0[0], root0[1], ground])
    new = {n: (a - shift) @ rot.T for n, a in kp.items()}
    return dataclasses.replace(motion, keypoints=new)


def place(motion: HumanMotion, placement: HumanPlacement | None) -> HumanMotion:
    """World-frame motion: rotate by yaw, translate by offset, retime, rename the tracked arm.

    With ``placement=None`` the motion is returned unchanged (world coordinates as given).
    """
    if placement is None:
        return motion
    rot = _rot_z(np.deg2rad(placement.yaw_deg))
    off = np.asarray(placement.offset, dtype=float)
    kps = motion.keypoints
    if not placement.root_motion and "pelvis" in kps:
        drift = kps["pelvis"] - kps["pelvis"][0]
        drift[:, 2] = 0.0  # keep crouches and jumps, drop the travel
        kps = {n: a - drift for n, a in kps.items()}
    kps = {n: a @ rot.T + off for n, a in kps.items()}
    kps = rename_arms(kps, placement.arm)
    # Env time tau maps to clip time t0 + time_offset + speed * tau.
    t = (motion.t - motion.t[0] - placement.time_offset) / placement.speed
    return HumanMotion(t=t, keypoints=kps, source=motion.source, loop=placement.loop)


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

"""``.npz`` motions: array ``t`` (T,) and one (T, 3) array per keypoint, world coordinates."""

from __future__ import annotations

import io
import zipfile

import numpy as np

from safeshield_env.errors import MotionFileError


def load_npz(where: str, data: bytes) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times and keypoints of an ``.npz`` file, taken as they are (no canonical frame).

    Parameters
    ----------
    where : str
        The file, for messages.
    data : bytes
        Its contents.

    Returns
    -------
    t : ndarray, shape (T,)
    keypoints : dict of str to ndarray, shape (T, 3)
    """
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        # allow_pickle=False: object arrays are refused rather than unpickled.
        raise MotionFileError(
            f"{where}: not a readable .npz archive of numeric arrays: {exc}"
        ) from None
    if "t" not in arrays:
        raise MotionFileError(f"{where}: no array 't' (sample times); arrays: {sorted(arrays)}")
    t = arrays.pop("t")
    if t.ndim != 1 or t.size < 2 or not _real(t):
        raise MotionFileError(
            f"{where}: array 't' must be real-valued with shape (T,), T >= 2; "
            f"got {t.dtype} {t.shape}"
        )
    if not arrays:
        raise MotionFileError(f"{where}: no keypoint arrays besides 't'")
    kps = {}
    for name, a in arrays.items():
        if a.shape != (t.size, 3) or not _real(a):
            raise MotionFileError(
                f"{where}: array {name!r} must be real-valued with shape ({t.size}, 3) to "
                f"match 't'; got {a.dtype} {a.shape}"
            )
        kps[name] = a.astype(float)
    return t.astype(float), kps


def _real(a: np.ndarray) -> bool:
    return bool(np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating))

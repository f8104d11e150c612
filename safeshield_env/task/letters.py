"""Demonstrations of letters drawn in a plane in front of the robot: S, M, C generated, any
letter from a file.

Every demonstration is an array ``(T_n, 6)`` of the end-effector state ``xi = [x, xdot]`` (world
frame, m and m/s) sampled at the control period ``dt`` (1/60 s by default), the format the HSMM
(``policies.hsmm``) learns from and the environment tracks.

Two sources give the same format:

* ``generate_demos``: a seeded generator. Each letter is a stroke of control points (unit
  height) turned into a uniform cubic B-spline, so the path is C2; the first and last control
  points are tripled, so every full demonstration starts and ends at rest (zero velocity and
  acceleration), with the pen held still for ``hold`` seconds before and after. Demonstrations
  differ in amplitude, duration, timing (a smooth monotone time warp) and shape (smooth,
  low-frequency deformations in and out of the plane). As in the paper (Sec. IV) a set mixes
  full and partial demonstrations, S: (1, 6), M: (1, 6), C: (3, 3); a partial one is a
  contiguous slice of a full drawing that starts part-way or ends early (as pbdlib's partial
  demonstrations), so it does not start, or does not end, at rest.
* ``load_demo_file``: demonstrations of any letter from an ``.npz`` file given by its
  path, either 2-D handwriting in pbdlib's format (e.g. the shared
  ``data/letters/pbdlib_2Dletters_SMC.npz``), lifted into the same plane, scaled to the same
  height and resampled to ``dt``, or 3-D ``[x, xdot]`` arrays in the world frame, resampled
  to ``dt``.

``make_demos`` picks one of the two (the env's ``demos`` option).

``reference`` gives the time-aligned mean of the full demonstrations, the environment's
tracking reference.

Plane convention: letter coordinates ``(u, v)`` (u to the letter's right, v up) map to the world as
``center + u * right + v * up``. With the defaults ``right = +y`` and ``up = +z`` the letters read
correctly in a plot of y (horizontal) against z, i.e. for a viewer facing the robot.
"""

from __future__ import annotations

import math
import re
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline, CubicHermiteSpline, CubicSpline

from safeshield_env.config import require
from safeshield_env.errors import DemoDataError

#: Control period (s): the sensor rate of the paper, 60 Hz.
DT: float = 1.0 / 60.0
#: The letters of the task.
LETTERS: tuple[str, ...] = ("S", "M", "C")
#: (full, partial) demonstration counts of the paper, Sec. IV.
PAPER_COUNTS: dict[str, tuple[int, int]] = {"S": (1, 6), "M": (1, 6), "C": (3, 3)}
#: Bumped whenever the generator's output for given parameters changes (model caches key on it).
GENERATOR_VERSION: int = 2

# Control-point spacing along the stroke, in letter heights: fine enough to follow the arcs,
# coarse enough that the B-spline smooths the shape noise.
_SPACING = 0.05
# Mean coefficient of the time warp's first harmonic (slower start and end than middle).
_EASE = -0.2
# Where extra control points go next to ends and corners, as fractions of the neighbour spacing.
_EASE_FRACTIONS = (0.12, 0.3, 0.55)


@dataclass(frozen=True)
class LetterTaskConfig:
    """Where and how the letters are drawn.

    Attributes
    ----------
    center : (x, y, z)
        World position (m) of the letter's centre; default 0.5 m in front of the robot base.
    height : float
        Letter height (m).
    right, up : (x, y, z)
        Directions of the letter's u (rightwards) and v (upwards) axes before tilting; they are
        orthonormalised (``up`` made orthogonal to ``right``).
    tilt_deg : float
        Rotation of the plane about ``right``; positive leans the top away from the robot (+x).
    mean_speed : float
        Mean drawing speed along the path (m/s), before the per-demonstration timing jitter.
    dt : float
        Sample period of the demonstrations (s).
    amplitude_jitter : float
        Std of the relative width and height scale between demonstrations.
    timing_jitter : float
        Std of the relative duration, and amplitude of the smooth time warp.
    shape_noise : float
        Std (m) of the smooth in-plane deformation of the stroke.
    depth_noise : float
        Std (m) of the smooth out-of-plane deformation (free-air drawing is not planar).
    offset_noise : float
        Std (m) of a whole-letter offset between demonstrations (in plane and in depth).
    partial_range : (lo, hi)
        A partial demonstration keeps a fraction of the samples drawn uniformly from this range.
    hold : float
        Time (s) the pen rests before and after each drawing, as a hand does; it gives the
        learnt model a state at rest at either end (without it the last state may be the whole
        last stroke, whose mean velocity the MPC keeps following past the end).
    """

    center: tuple[float, float, float] = (0.5, 0.0, 0.45)
    height: float = 0.28
    right: tuple[float, float, float] = (0.0, 1.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    tilt_deg: float = 0.0
    mean_speed: float = 0.25
    dt: float = DT
    amplitude_jitter: float = 0.05
    timing_jitter: float = 0.08
    shape_noise: float = 0.004
    depth_noise: float = 0.005
    offset_noise: float = 0.004
    partial_range: tuple[float, float] = (0.4, 0.75)
    hold: float = 0.25

    def __post_init__(self) -> None:
        for name in ("center", "right", "up"):
            v = getattr(self, name)
            ok = len(v) == 3 and all(math.isfinite(c) for c in v)
            require(ok, name, "must be 3 finite numbers")
        require(self.height > 0, "height", f"must be > 0, got {self.height}")
        require(self.mean_speed > 0, "mean_speed", f"must be > 0, got {self.mean_speed}")
        require(self.dt > 0, "dt", f"must be > 0, got {self.dt}")
        require(self.hold >= 0, "hold", f"must be >= 0, got {self.hold}")
        require(abs(self.tilt_deg) < 90, "tilt_deg", f"must be in (-90, 90), got {self.tilt_deg}")
        for name in (
            "amplitude_jitter",
            "timing_jitter",
            "shape_noise",
            "depth_noise",
            "offset_noise",
        ):
            require(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        # Larger jitter would mostly hit the clipping of the time warp in _draw.
        require(
            self.timing_jitter < 0.2, "timing_jitter", f"must be < 0.2, got {self.timing_jitter}"
        )
        lo, hi = self.partial_range
        require(0 < lo <= hi < 1, "partial_range", f"must satisfy 0 < lo <= hi < 1, got {lo, hi}")
        r, u = np.asarray(self.right, float), np.asarray(self.up, float)
        require(np.linalg.norm(r) > 1e-9, "right", "must be non-zero")
        u_perp = u - (u @ r) / (r @ r) * r
        require(np.linalg.norm(u_perp) > 1e-9, "up", "must not be parallel to 'right'")

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit vectors ``(right, up, normal)`` of the drawing plane after tilting.

        ``normal = right x up`` points away from the robot for the default axes (+x).
        """
        r = np.asarray(self.right, float)
        r = r / np.linalg.norm(r)
        u = np.asarray(self.up, float)
        u = u - (u @ r) * r
        u = u / np.linalg.norm(u)
        n = np.cross(r, u)
        a = math.radians(self.tilt_deg)
        # Rotating about `right`: the top moves along +normal, i.e. away from the robot.
        up_t = math.cos(a) * u + math.sin(a) * n
        n_t = np.cross(r, up_t)
        return r, up_t, n_t

    def to_world(self, uvw: np.ndarray) -> np.ndarray:
        """Map plane coordinates ``(..., 2)`` (u, v) or ``(..., 3)`` (u, v, depth) in m to world."""
        uvw = np.asarray(uvw, float)
        r, u, n = self.axes()
        basis = np.stack([r, u, n])[: uvw.shape[-1]]
        return np.asarray(self.center, float) + uvw @ basis

    def vectors_to_world(self, uvw: np.ndarray) -> np.ndarray:
        """Map plane-frame vectors (velocities) ``(..., 2)`` or ``(..., 3)`` to the world frame."""
        uvw = np.asarray(uvw, float)
        r, u, n = self.axes()
        return uvw @ np.stack([r, u, n])[: uvw.shape[-1]]


class Demos(list):
    """A list of demonstrations ``(T_n, 6)`` that also says which ones are full.

    It is a plain ``list`` of arrays for every consumer (``HSMM.fit(demos)``); the extra
    attributes let ``reference`` pick the full demonstrations.

    Attributes
    ----------
    letter : str
        The letter.
    is_full : tuple of bool
        Per demonstration: True for a full drawing (starts and ends at rest).
    dt : float
        Sample period (s).
    source : str
        Where the demonstrations came from.
    """

    def __init__(
        self,
        demos: Sequence[np.ndarray],
        letter: str,
        is_full: Sequence[bool],
        dt: float,
        source: str,
    ) -> None:
        super().__init__(demos)
        if len(is_full) != len(demos):
            raise DemoDataError(
                f"{source}: {len(is_full)} full-flags for {len(demos)} demonstrations"
            )
        self.letter = letter
        self.is_full = tuple(bool(f) for f in is_full)
        self.dt = float(dt)
        self.source = source

    @property
    def full(self) -> list[np.ndarray]:
        """The full demonstrations."""
        return [d for d, f in zip(self, self.is_full) if f]

    @property
    def partial(self) -> list[np.ndarray]:
        """The partial demonstrations."""
        return [d for d, f in zip(self, self.is_full) if not f]


def check_letter(letter: object) -> str:
    """Return ``letter`` upper-cased if it is one of ``LETTERS``, else raise DemoDataError."""
    if isinstance(letter, str) and letter.upper() in LETTERS:
        return letter.upper()
    raise DemoDataError(f"unknown letter {letter!r}: expected one of {', '.join(LETTERS)}")


# --- letter shapes ----------------------------------------------------------------------------


def _arc(cx: float, cy: float, rx: float, ry: float, a0: float, a1: float) -> np.ndarray:
    th = np.radians(np.linspace(a0, a1, 400))
    return np.stack([cx + rx * np.cos(th), cy + ry * np.sin(th)], axis=1)


def _resample_polyline(p: np.ndarray, spacing: float) -> np.ndarray:
    """Points at (nearly) equal arc length ``spacing`` along polyline ``p``, ends included."""
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(round(s[-1] / spacing)) + 1)
    si = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(si, s, p[:, k]) for k in range(p.shape[1])], axis=1)


def _ease(pts: np.ndarray, special: Sequence[int]) -> np.ndarray:
    """Insert control points at growing distances next to each ``special`` point.

    The pen's speed follows the control-point spacing (uniform knots), so the extra points make it
    slow down into, and speed up out of, the ends and corners over a few knot intervals.
    """
    out = []
    special = set(special)
    for i in range(len(pts)):
        if i in special and i > 0:
            out.extend(pts[i] + f * (pts[i - 1] - pts[i]) for f in _EASE_FRACTIONS[::-1])
        out.append(pts[i])
        if i in special and i + 1 < len(pts):
            out.extend(pts[i] + f * (pts[i + 1] - pts[i]) for f in _EASE_FRACTIONS)
    return np.asarray(out)


def _stroke(letter: str) -> tuple[np.ndarray, np.ndarray]:
    """Unique control points (unit height, centred) and the multiplicity of each.

    Multiplicity 3 at the ends gives rest there (zero velocity and acceleration of the cubic
    B-spline); the corners of M are kept as control points with eased spacing, so the pen slows
    down there as a hand does.
    """
    if letter == "S":
        # Upper arc counter-clockwise from the upper right to the middle, lower arc clockwise
        # from the middle to the lower left: tangent-continuous at the middle.
        path = np.concatenate(
            [_arc(0.0, 0.25, 0.3, 0.25, 20.0, 270.0), _arc(0.0, -0.25, 0.3, 0.25, 90.0, -160.0)[1:]]
        )
        pts = _resample_polyline(path, _SPACING)
        special = [0, len(pts) - 1]
    elif letter == "C":
        pts = _resample_polyline(_arc(0.05, 0.0, 0.4, 0.5, 50.0, 310.0), _SPACING)
        special = [0, len(pts) - 1]
    else:  # M: up, down to the middle, up, down.
        corners = np.array([[-0.35, -0.5], [-0.35, 0.5], [0.0, -0.15], [0.35, 0.5], [0.35, -0.5]])
        pieces: list[np.ndarray] = []
        special = [0]
        for a, b in zip(corners[:-1], corners[1:]):
            seg = _resample_polyline(np.stack([a, b]), _SPACING)
            pieces.append(seg if not pieces else seg[1:])
            special.append(sum(len(p) for p in pieces) - 1)
        pts = np.concatenate(pieces)
    pts = _ease(pts, special)
    mult = np.ones(len(pts), int)
    mult[0] = mult[-1] = 3
    return pts, mult


def _spline(ctrl: np.ndarray) -> tuple[BSpline, float, float]:
    """Uniform (unclamped) cubic B-spline of control points ``(n, dim)`` and its domain."""
    n = len(ctrl)
    knots = np.arange(n + 4, dtype=float)
    return BSpline(knots, ctrl, 3, extrapolate=False), 3.0, float(n)


def _path_length(spl: BSpline, u0: float, u1: float) -> float:
    uu = np.linspace(u0, u1, 4000)
    return float(np.linalg.norm(np.diff(spl(uu), axis=0), axis=1).sum())


def _draw(letter: str, cfg: LetterTaskConfig, rng: np.random.Generator) -> np.ndarray:
    """One full, randomised drawing of ``letter``: array ``(T, 6)`` in the world frame."""
    pts, mult = _stroke(letter)
    h = cfg.height
    sx = h * (1.0 + cfg.amplitude_jitter * rng.standard_normal())
    sy = h * (1.0 + cfg.amplitude_jitter * rng.standard_normal())
    uv = pts * np.array([sx, sy])
    # Smooth deformation: a few low-frequency sinusoids along the stroke, so demonstrations differ
    # in shape like handwriting does, without wiggles (i.i.d. noise per control point would also
    # modulate the speed, which follows the control-point spacing). Applied to the unique points
    # before duplication, so the tripled end points stay identical and the rest at the ends holds.
    s_arc = np.linspace(0.0, 1.0, len(uv))[:, None]
    k = np.arange(1, 5)[None, :]
    sigma = np.array([cfg.shape_noise, cfg.shape_noise, cfg.depth_noise])
    coef = rng.standard_normal((2, 4, 3)) / k.T[None]  # (sin/cos, k, dim), 1/k spectrum
    basis_s, basis_c = np.sin(np.pi * k * s_arc), np.cos(np.pi * k * s_arc)
    norm = np.sqrt(np.sum(1.0 / k.astype(float) ** 2))  # unit variance at a point, on average
    noise = (basis_s @ coef[0] + basis_c @ coef[1]) / norm * sigma
    offset = cfg.offset_noise * rng.standard_normal(3)
    uvw = np.concatenate([uv, np.zeros((len(uv), 1))], axis=1) + noise + offset
    ctrl = np.repeat(uvw, mult, axis=0)
    spl, u0, u1 = _spline(ctrl)
    length = _path_length(spl, u0, u1)
    duration = length / (cfg.mean_speed * (1.0 + cfg.timing_jitter * rng.standard_normal()))
    n_samples = max(4, int(round(duration / cfg.dt)) + 1)
    duration = (n_samples - 1) * cfg.dt
    tau = np.linspace(0.0, 1.0, n_samples)
    # Smooth monotone time warp phi(tau), phi(0) = 0, phi(1) = 1, phi' = 1 + a1 cos + a2 cos > 0.
    # The mean a1 < 0 slows the ends and speeds up the middle, like a hand's bell-shaped speed.
    a1, a2 = np.clip(
        cfg.timing_jitter * rng.standard_normal(2) + (_EASE, 0.0), (-0.55, -0.3), (0.3, 0.3)
    )  # |a1| + |a2| <= 0.85: phi' >= 0.15
    two_pi = 2 * np.pi
    phi = tau + a1 * np.sin(two_pi * tau) / two_pi + a2 * np.sin(2 * two_pi * tau) / (2 * two_pi)
    dphi = 1.0 + a1 * np.cos(2 * np.pi * tau) + a2 * np.cos(4 * np.pi * tau)
    u = u0 + phi * (u1 - u0)
    u[-1] = u1 - 1e-12 * (u1 - u0)  # the spline is defined on [u0, u1); stay inside
    pos = spl(u)
    vel = spl.derivative()(u) * ((u1 - u0) * dphi / duration)[:, None]
    vel[0] = 0.0  # exactly zero by construction; remove round-off
    vel[-1] = 0.0
    xi = np.concatenate([cfg.to_world(pos), cfg.vectors_to_world(vel)], axis=1)
    n_hold = int(round(cfg.hold / cfg.dt))
    # Holding still at zero velocity and acceleration keeps the trajectory C2.
    return np.concatenate([np.repeat(xi[:1], n_hold, 0), xi, np.repeat(xi[-1:], n_hold, 0)])


def generate_demos(
    letter: str,
    config: LetterTaskConfig | None = None,
    seed: int | np.random.Generator = 0,
    n_full: int | None = None,
    n_partial: int | None = None,
) -> Demos:
    """Seeded demonstrations of ``letter``: full ones first, then partial ones.

    Parameters
    ----------
    letter : {"S", "M", "C"}
        The letter.
    config : LetterTaskConfig, optional
        Plane, size, speed and variation; defaults to ``LetterTaskConfig()``.
    seed : int or numpy.random.Generator
        Source of all randomness.
    n_full, n_partial : int, optional
        Counts; default to the paper's (``PAPER_COUNTS``).

    Returns
    -------
    Demos
        A list of arrays ``(T_n, 6)``, ``xi = [x, xdot]`` sampled at ``config.dt``. Partial
        demonstrations alternate between starting part-way (to the end) and ending early (from
        the start); each keeps a fraction ``config.partial_range`` of its drawing.
    """
    letter = check_letter(letter)
    cfg = config if config is not None else LetterTaskConfig()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    nf, npart = PAPER_COUNTS[letter]
    nf = nf if n_full is None else int(n_full)
    npart = npart if n_partial is None else int(n_partial)
    if nf < 0 or npart < 0 or nf + npart == 0:
        raise DemoDataError(f"n_full={nf}, n_partial={npart}: need >= 0 each and at least one demo")
    demos: list[np.ndarray] = [_draw(letter, cfg, rng) for _ in range(nf)]
    lo, hi = cfg.partial_range
    for i in range(npart):
        full = _draw(letter, cfg, rng)
        keep = max(4, int(round(rng.uniform(lo, hi) * len(full))))
        demos.append(full[len(full) - keep :] if i % 2 == 0 else full[:keep])
    return Demos(demos, letter, [True] * nf + [False] * npart, cfg.dt, f"generated:{letter}")


# --- demonstrations from files ----------------------------------------------------------------

#: Sample period (s) of a demonstration file without a ``dt`` array (pbdlib's).
FILE_DT = 0.01
#: What a letter's name may be in a file (and in a policy config): letters and digits.
LETTER_NAME = re.compile(r"[A-Za-z0-9]+")


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise DemoDataError(f"letter data file {path} not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DemoDataError(f"{path}: not a readable .npz file ({exc})") from None


def file_letters(path: str | Path) -> tuple[str, ...]:
    """Letters a demonstration file holds (names ``L`` of its ``L_x`` / ``L_xi`` arrays)."""
    arrays = _read_arrays(Path(path))
    names = {k.rsplit("_", 1)[0] for k in arrays if k.endswith(("_x", "_xi"))}
    return tuple(sorted(n for n in names if LETTER_NAME.fullmatch(n)))


def _array(arrays: dict[str, np.ndarray], path: Path, key: str) -> np.ndarray:
    """``arrays[key]`` as a finite float array."""
    a = arrays[key]
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise DemoDataError(f"{path}: array {key!r} must be numeric, got {a.dtype}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise DemoDataError(f"{path}: array {key!r} has NaN/inf values")
    return a


def _resample(
    t0: np.ndarray, x: np.ndarray, v: np.ndarray | None, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities at ``k dt`` over ``[0, t0[-1]]`` (Hermite when ``v`` given)."""
    n = int(math.floor(t0[-1] / dt + 1e-9)) + 1
    tq = np.arange(n) * dt
    spl = CubicHermiteSpline(t0, x, v, axis=0) if v is not None else CubicSpline(t0, x, axis=0)
    return spl(tq), spl(tq, 1)


def load_demo_file(
    letter: str,
    path: str | Path,
    config: LetterTaskConfig | None = None,
    duration: float | None = None,
) -> Demos:
    """Demonstrations of ``letter`` from an ``.npz`` file, resampled to ``config.dt``.

    Accepted arrays (``L`` is the letter's name, letters and digits, e.g. ``A``; looked up as
    given, then upper-cased):

    ``L_x`` of shape ``(N, T, 2)``, optional ``L_dx`` of the same shape
        2-D handwriting, pbdlib's format (the shared ``data/letters`` files). Lifted into the
        drawing plane of ``config``; all demonstrations get the same scale (their median
        vertical extent becomes ``config.height``) and the same centre (of their common bounding
        box), so their natural variation is kept; they share one time scale too (by default the
        one that gives a mean speed of ``config.mean_speed``), so they stay time-aligned as in
        the file. ``L_dx`` is only checked: velocities are the derivative of the position
        spline, so ``x`` and ``xdot`` agree after resampling (pbdlib's ``dx`` are finite
        differences).
    ``L_x`` of shape ``(N, T, 3)`` (optional ``L_dx``, same shape), or ``L_xi`` ``(N, T, 6)``
        3-D end-effector states ``[x, xdot]`` in the world frame (m, m/s), taken as they are:
        no lift, no scaling, their own timing (unless ``duration`` is given). Velocities, when
        given, are interpolated with the positions (cubic Hermite); otherwise they are the
        derivative of the position spline.
    ``dt``, a single number (optional)
        The file's sample period in seconds; default ``FILE_DT`` (0.01 s, pbdlib's).
    ``L_full`` of shape ``(N,)`` (optional)
        Which demonstrations are full drawings (start and end at rest) and make the env's
        reference; default all.

    Parameters
    ----------
    letter : str
        The letter (any name the file has).
    path : str or Path
        The ``.npz`` file.
    config : LetterTaskConfig, optional
        Plane, size, speed and ``dt``.
    duration : float, optional
        Duration (s) of every demonstration (a common time stretch).

    Returns
    -------
    Demos
        Arrays ``(T', 6)`` at ``config.dt``.

    Raises
    ------
    DemoDataError
        Naming the file and the array: missing file or letter (listing the letters the file
        has), wrong shape or dtype, NaN/inf, bad ``dt``, zero extent.
    """
    cfg = config if config is not None else LetterTaskConfig()
    path = Path(path)
    if not (isinstance(letter, str) and LETTER_NAME.fullmatch(letter)):
        raise DemoDataError(f"{path}: letter must be a name of letters and digits, got {letter!r}")
    arrays = _read_arrays(path)
    name = next(
        (n for n in (letter, letter.upper()) if f"{n}_x" in arrays or f"{n}_xi" in arrays), None
    )
    if name is None:
        has = sorted({k.rsplit("_", 1)[0] for k in arrays if k.endswith(("_x", "_xi"))})
        raise DemoDataError(
            f"{path}: array {letter + '_x'!r} missing (no {letter + '_x'!r} or {letter + '_xi'!r};"
            f" letters in the file: {has or 'none'}; arrays: {sorted(arrays)})"
        )
    dt0 = FILE_DT
    if "dt" in arrays:
        dt_arr = np.asarray(arrays["dt"], dtype=float)
        if dt_arr.size != 1 or not np.isfinite(dt_arr).all() or float(dt_arr.ravel()[0]) <= 0:
            raise DemoDataError(f"{path}: array 'dt' must be one positive number, got {dt_arr}")
        dt0 = float(dt_arr.ravel()[0])
    if f"{name}_xi" in arrays:
        key = f"{name}_xi"
        xi = _array(arrays, path, key)
        if xi.ndim != 3 or xi.shape[2] != 6 or xi.shape[0] < 1 or xi.shape[1] < 4:
            raise DemoDataError(
                f"{path}: array {key!r} has shape {xi.shape}, expected (N, T>=4, 6)"
            )
        x, v = xi[..., :3], xi[..., 3:]
    else:
        key = f"{name}_x"
        x = _array(arrays, path, key)
        if x.ndim != 3 or x.shape[2] not in (2, 3) or x.shape[0] < 1 or x.shape[1] < 4:
            raise DemoDataError(
                f"{path}: array {key!r} has shape {x.shape}, expected (N, T>=4, 2) or (N, T>=4, 3)"
            )
        v = None
        dkey = f"{name}_dx"
        if dkey in arrays:
            v = _array(arrays, path, dkey)
            if v.shape != x.shape:
                raise DemoDataError(
                    f"{path}: array {dkey!r} has shape {v.shape}, expected {x.shape}"
                )
    full_key = f"{name}_full"
    is_full = [True] * x.shape[0]
    if full_key in arrays:
        f = np.asarray(arrays[full_key])
        if f.shape != (x.shape[0],) or f.dtype != bool:
            raise DemoDataError(
                f"{path}: array {full_key!r} must be {x.shape[0]} booleans, got {f.dtype} {f.shape}"
            )
        if not f.any():
            raise DemoDataError(f"{path}: array {full_key!r} marks no demonstration as full")
        is_full = f.tolist()
    t0 = np.arange(x.shape[1]) * dt0
    if x.shape[2] == 2:
        extent_v = np.median(x[:, :, 1].max(axis=1) - x[:, :, 1].min(axis=1))
        if extent_v <= 0:
            raise DemoDataError(f"{path}: array {key!r} has zero vertical extent")
        lo, hi = x.reshape(-1, 2).min(axis=0), x.reshape(-1, 2).max(axis=0)
        uv = (x - 0.5 * (lo + hi)) * (cfg.height / extent_v)
        if duration is None:
            length = np.linalg.norm(np.diff(uv, axis=1), axis=2).sum(axis=1).mean()
            duration = length / cfg.mean_speed
        pos, vel = cfg.to_world(uv), None  # velocities: the derivative of the lifted spline
    else:
        pos, vel = x, v
    if duration is not None and not duration > 0:
        raise DemoDataError(f"duration must be > 0, got {duration}")
    stretch = 1.0 if duration is None else duration / t0[-1]
    demos = []
    for n in range(x.shape[0]):
        p, pv = _resample(t0 * stretch, pos[n], None if vel is None else vel[n] / stretch, cfg.dt)
        demos.append(np.concatenate([p, pv], axis=1))
    return Demos(demos, name, is_full, cfg.dt, f"{path}:{key}")


def make_demos(
    letter: str,
    config: LetterTaskConfig | None = None,
    source: str | Path | None = None,
    seed: int | np.random.Generator = 0,
) -> Demos:
    """The demonstrations of a task: generated or from a file.

    Parameters
    ----------
    letter : str
        Without ``source`` one of ``LETTERS``; with it, any letter the file has.
    config : LetterTaskConfig, optional
        Plane, size, speed, ``dt``.
    source : str or Path, optional
        ``None``: ``generate_demos`` (seeded); a path: ``load_demo_file``.
    seed : int or numpy.random.Generator
        Seed of the generator (unused for files).
    """
    if source is None:
        return generate_demos(letter, config, seed=seed)
    return load_demo_file(letter, source, config)


# --- reference --------------------------------------------------------------------------------


def _check_demos(demos: Sequence[np.ndarray], what: str = "demos") -> list[np.ndarray]:
    if len(demos) == 0:
        raise DemoDataError(f"{what}: no demonstrations")
    out = []
    for i, d in enumerate(demos):
        a = np.asarray(d, dtype=float)
        if a.ndim != 2 or a.shape[1] != 6 or a.shape[0] < 2:
            raise DemoDataError(f"{what}[{i}]: shape {a.shape}, expected (T >= 2, 6)")
        if not np.all(np.isfinite(a)):
            raise DemoDataError(f"{what}[{i}]: NaN/inf values")
        out.append(a)
    return out


def reference(demos: Sequence[np.ndarray], dt: float | None = None) -> tuple[np.ndarray, float]:
    """Time-aligned mean of the full demonstrations: the tracking reference.

    Each full demonstration is mapped to a normalised phase in [0, 1] and resampled to the mean
    number of samples; velocities are scaled by the time stretch so each stays the derivative of
    its resampled positions. The reference is the mean over demonstrations.

    Parameters
    ----------
    demos : Demos or sequence of arrays (T_n, 6)
        With ``Demos``, only the full ones are used; a plain sequence is taken as all full.
    dt : float, optional
        Sample period; default ``demos.dt`` or ``DT``.

    Returns
    -------
    xi_ref : ndarray, shape (T, 6)
        Reference ``[x, xdot]`` at ``t = k dt``.
    duration : float
        ``(T - 1) * dt`` in seconds.
    """
    full = demos.full if isinstance(demos, Demos) else list(demos)
    dt = float(dt if dt is not None else getattr(demos, "dt", DT))
    full = _check_demos(full, "full demonstrations")
    n_ref = int(round(np.mean([len(d) for d in full])))
    phase = np.linspace(0.0, 1.0, n_ref)
    acc = np.zeros((n_ref, 6))
    for d in full:
        ph = np.linspace(0.0, 1.0, len(d))
        r = np.stack([np.interp(phase, ph, d[:, k]) for k in range(6)], axis=1)
        r[:, 3:] *= (len(d) - 1) / (n_ref - 1)
        acc += r
    return acc / len(full), (n_ref - 1) * dt

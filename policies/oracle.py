"""The ceiling: the fastest schedule along the letter's path that a robot knowing the people's
true future could drive without coming within ``margin`` of them (non-causal; NOT a policy).

For a DrawLetter env (``SafeShield/DrawLetter-v1`` and its shielded twin) after
``env.reset(seed=s)`` the people of the episode and their whole future motion are fixed.
[`oracle_episode`][policies.oracle.oracle_episode] reads that future from the env's internals
and computes, on a grid, the earliest time at which the arm can have drawn the whole letter.
It is what a user compares the shielded policies with; no policy can know what it knows.

Model
-----
- **The path.** The reference positions ``env.task.ref[:, :3]`` (a polyline through the
  reference's samples), resampled by arc length at ``ds`` (<= 2 mm). The arm's joints along
  it are the controller's, ``robot_model.predict_plan(q0, path)`` from the joints at reset;
  ``predict_plan``'s link enclosures of each 2 mm interval (each link swept over the straight
  joint line between two samples) stand for the arm anywhere in that interval. The capsules
  enclose the PyBullet links, so a capsule clearance ``>= margin`` implies a PyBullet distance
  ``>= margin``.
- **The motion.** The arm starts at rest at the path's start at ``t = 0`` and moves forward
  along the path with a tangential speed profile, one constant tangential acceleration per
  control step ``dt``, ``|a| <= a_max``. On the grid the speed takes the levels
  ``k dv`` with ``dv = a_max dt / levels`` (default ``levels = 10``: 0.017 m/s) and an
  acceleration changes it by at most ``levels`` levels a step; positions are multiples of
  ``dv dt / 2`` (0.14 mm), so every step lands on the grid exactly and the search over
  (control step, position, speed level) is exact on that grid.
- **The speed cap** (``speed_cap``), at every position the step passes:
  ``"reference"``: never faster than the reference's own speed ``|xdot|`` at that point of the
  path; ``"robot"``: the arm may catch up after a wait, up to ``min(v_max, sqrt(a_max /
  curvature))`` (the curvature term keeps the normal acceleration ``v^2 kappa <= a_max``;
  curvature from the turning angles of the reference's polyline), never below the reference's
  speed. On the grid a cap is rounded *up* to the next speed level (at most ``dv`` faster:
  a cap below one level, at the letter's corners, would otherwise stop the arm there for
  good; at least one level), and a step's speed is its larger end speed. The grid's end is
  the path's end rounded up to a reachable grid position (< 0.3 mm beyond it, clamped there).
- **Safety.** A step that moves (any nonzero speed at either end) from position ``s`` to
  ``s'`` during control step ``t`` is allowed only if every link enclosure of every path
  interval touching ``[s, s']`` is at least ``margin`` from every body part capsule (the
  segments between the part's keypoints plus its radius, the shapes the env's contact monitor
  uses) at each of ``substeps + 1`` instants evenly spread over ``[t dt, (t + 1) dt]``
  (``substeps``: the env's physics substeps, at least 4). Between those instants a body
  point moves at most ``max_speed dt / substeps``, which is not checked
  (``OracleResult.body_step`` reports the largest such move of a keypoint in the episode).
  Waiting (speed 0 at both ends of the step) needs nothing: a contact with a robot at rest
  is not counted by the env.
- **Completion.** The end of the path reached at rest; the env's success test also needs env
  time ``>= ref_duration`` (the reference is over), so the completion time is
  ``max(arrival, ref_duration)`` (in v1 and in v2, whose clock follows the robot but never
  runs ahead of env time). The limit is the env's episode time (10 s).

The grid errs on the optimistic side where a cap binds (the rounding up): the
``"reference"`` cap's times shrink with coarser grids (reaching, 10 test seeds, 5 cm: 6.12 /
6.20 / 6.68 s at ``levels`` 6 / 8 / 10); the ``"robot"`` cap's hardly move. The instants
checked are optimistic too (a body point faster than ``body_step`` per instant could pass
between them), the link enclosures conservative (a PyBullet distance some millimetres above
the capsule clearance).

The clearance table ``C[instant, interval]`` (all links x all parts, min) is computed once per
episode in a compiled kernel ([`OracleProblem`][policies.oracle.OracleProblem], via
[`prepare`][policies.oracle.prepare]); [`solve`][policies.oracle.solve] then runs the
reachability search for one margin and cap (the benchmark solves several per table).
What it is not: a policy (it reads the future), or a bound for other paths (it keeps to the
letter's path: a robot that detours around the people could be faster).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.jit import jit
from safeshield_env.shield.sets import segment_distance

__all__ = [
    "SPEED_CAPS",
    "OracleProblem",
    "OracleResult",
    "oracle_episode",
    "prepare",
    "solve",
]

#: The speed caps ``oracle_episode`` takes.
SPEED_CAPS = ("reference", "robot")
#: Clearances above this (m) are stored as a lower bound (bounding spheres) instead of exactly:
#: ``solve`` takes margins up to it.
DEFAULT_CUT = 0.3
#: Speed levels per ``a_max dt`` (the grid's resolution: ``dv = a_max dt / levels``).
DEFAULT_LEVELS = 10
#: At most this many (the levels up to ``v_max`` are bits of one int64 in the search).
MAX_LEVELS = 10


@dataclass(frozen=True)
class OracleResult:
    """The ceiling of one episode.

    Attributes
    ----------
    complete : bool
        The end of the path reached at rest (and the reference over) within the limit.
    time_s : float
        Completion time (s), ``max(arrival, ref_duration)``; the limit when incomplete.
    progress : float
        Fraction of the path's arc length reached by ``time_s`` (1.0 when complete; when
        incomplete, the farthest position of a schedule that is safe up to the limit).
    schedule : ndarray, shape (steps + 1,)
        Arc-length fraction at every control step ``0 .. steps`` (``steps = time_s / dt``,
        rounded up).
    margin : float
        The clearance kept while moving (m).
    speed_cap : str
        ``"reference"`` or ``"robot"``.
    speed : ndarray, shape (steps + 1,)
        Tangential speed (m/s) at every control step (constant acceleration in between).
    path_length : float
        The path's arc length (m).
    body_step : float
        The largest move (m) of a body keypoint between two consecutive checked instants.
    arrival_s : float
        When the arm reached the path's end at rest (s; NaN when it did not).
    """

    complete: bool
    time_s: float
    progress: float
    schedule: np.ndarray
    margin: float
    speed_cap: str
    speed: np.ndarray = None  # type: ignore[assignment]
    path_length: float = float("nan")
    body_step: float = float("nan")
    arrival_s: float = float("nan")

    @property
    def waits(self) -> int:
        """How often the schedule comes to rest before the end (its stops; coming to rest at
        the end is not one)."""
        moving = np.asarray(self.speed) > 0
        return max(int(np.count_nonzero(moving[:-1] & ~moving[1:])) - int(self.complete), 0)


@dataclass(frozen=True, eq=False)
class OracleProblem:
    """One episode's geometry, ready for [`solve`][policies.oracle.solve].

    Attributes
    ----------
    path : ndarray, shape (J + 1, 3)
        The path resampled by arc length (``J`` intervals of ``ds`` m).
    ds : float
        Path interval (m).
    joints : ndarray, shape (J + 1, n)
        The controller's joints at every path sample.
    clearance : ndarray, shape (steps, J)
        Per control step and path interval, the smallest clearance (m) of the interval's link
        enclosures from the body parts over the step's checked instants (exact below ``cut``,
        a lower bound above it).
    v_ref : ndarray, shape (J + 1,)
        The reference's speed (m/s) at every path sample.
    v_robot : ndarray, shape (J + 1,)
        The ``"robot"`` cap (m/s): ``max(v_ref, min(v_max, sqrt(a_max / curvature)))``.
    dt, a_max, v_max, ref_duration, limit_s : float
        Control period, limits, reference duration and the episode limit (s).
    substeps : int
        Checked instants per control step, minus one.
    levels : int
        Speed levels per ``a_max dt``.
    cut : float
        Clearances are exact up to this (m).
    body_step : float
        The largest move (m) of a body keypoint between consecutive checked instants.
    """

    path: np.ndarray
    ds: float
    joints: np.ndarray
    clearance: np.ndarray
    v_ref: np.ndarray
    v_robot: np.ndarray
    dt: float
    a_max: float
    v_max: float
    ref_duration: float
    limit_s: float
    substeps: int
    levels: int
    cut: float
    body_step: float

    @property
    def length(self) -> float:
        """The path's arc length (m)."""
        return self.ds * (len(self.path) - 1)

    @property
    def steps(self) -> int:
        """Control steps within the limit."""
        return self.clearance.shape[0]

    def cap(self, speed_cap: str) -> np.ndarray:
        """The speed cap (m/s) at every path sample, before rounding to the grid."""
        _check_cap(speed_cap)
        return self.v_ref if speed_cap == "reference" else self.v_robot


def _check_cap(speed_cap: str) -> None:
    if speed_cap not in SPEED_CAPS:
        raise ConfigError(f"speed_cap must be one of {SPEED_CAPS}, got {speed_cap!r}")


def _check_margin(margin: float, cut: float = math.inf) -> float:
    m = float(margin)
    if not (m >= 0.0 and math.isfinite(m)):
        raise ConfigError(f"margin must be a finite number >= 0 (m), got {margin!r}")
    if m > cut:
        raise ConfigError(f"margin {m} m is above the clearance table's cut {cut} m")
    return m


# ------------------------------------------------------------------------------ geometry


@jit
def _gap(la, lb, lr, j, m, a, b, r):
    """Clearance (m) of link enclosure ``(la, lb, lr)[j, m]`` from the capsule ``[a, b]`` of
    radius ``r``."""
    return (
        segment_distance(
            la[j, m, 0], la[j, m, 1], la[j, m, 2], lb[j, m, 0], lb[j, m, 1], lb[j, m, 2],
            a[0], a[1], a[2], b[0], b[1], b[2],
        )
        - lr[j, m]
        - r
    )  # fmt: skip


@jit
def _clearance_table(la, lb, lr, seg, pr, cut):
    """``C[l, j]``: the smallest clearance of the link enclosures ``(la, lb, lr)[j]`` (J, M)
    from the part capsules ``seg[l]`` (P, 2, 3) with radii ``pr`` (P,).

    Exact where it is below ``cut``; above, a lower bound (>= ``cut``). Bounding spheres prune:
    a part whose sphere is more than ``cut`` from the interval's counts as that bound, and a
    link whose sphere cannot come closer to the part than the best so far is skipped."""
    n_i, n_p = seg.shape[0], seg.shape[1]
    n_j, n_m = la.shape[0], la.shape[1]
    # bounding spheres: every link enclosure, and all of an interval's
    lc = np.empty((n_j, n_m, 3))
    lrad = np.empty((n_j, n_m))
    cj = np.empty((n_j, 3))
    rj = np.empty(n_j)
    for j in range(n_j):
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for m in range(n_m):
            half = 0.0
            for c in range(3):
                lc[j, m, c] = 0.5 * (la[j, m, c] + lb[j, m, c])
                half += (lb[j, m, c] - la[j, m, c]) ** 2
                lo[c] = min(lo[c], la[j, m, c], lb[j, m, c])
                hi[c] = max(hi[c], la[j, m, c], lb[j, m, c])
            lrad[j, m] = 0.5 * math.sqrt(half) + lr[j, m]
        for c in range(3):
            cj[j, c] = 0.5 * (lo[c] + hi[c])
        r = 0.0
        for m in range(n_m):
            da = 0.0
            db = 0.0
            for c in range(3):
                da += (la[j, m, c] - cj[j, c]) ** 2
                db += (lb[j, m, c] - cj[j, c]) ** 2
            r = max(r, math.sqrt(max(da, db)) + lr[j, m])
        rj[j] = r
    pc = np.empty((n_p, 3))
    prad = np.empty(n_p)
    out = np.empty((n_i, n_j))
    for i in range(n_i):
        for p in range(n_p):
            half = 0.0
            for c in range(3):
                pc[p, c] = 0.5 * (seg[i, p, 0, c] + seg[i, p, 1, c])
                half += (seg[i, p, 1, c] - seg[i, p, 0, c]) ** 2
            prad[p] = 0.5 * math.sqrt(half) + pr[p]
        bp, bm = -1, -1  # the closest pair of the previous interval: likely this one's
        for j in range(n_j):
            best = np.inf
            if bp >= 0:
                best = _gap(la, lb, lr, j, bm, seg[i, bp, 0], seg[i, bp, 1], pr[bp])
            for p in range(n_p):
                d = 0.0
                for c in range(3):
                    d += (pc[p, c] - cj[j, c]) ** 2
                bound = math.sqrt(d) - rj[j] - prad[p]
                if bound >= best:
                    continue
                if bound > cut:
                    best = bound
                    bp = -1
                    continue
                for m in range(n_m):
                    d = 0.0
                    for c in range(3):
                        d += (pc[p, c] - lc[j, m, c]) ** 2
                    if math.sqrt(d) - lrad[j, m] - prad[p] >= best:
                        continue
                    g = _gap(la, lb, lr, j, m, seg[i, p, 0], seg[i, p, 1], pr[p])
                    if g < best:
                        best, bp, bm = g, p, m
            out[i, j] = best
    return out


def _resample(
    points: np.ndarray, ds: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Samples every ``<= ds`` m by arc length ``(J + 1, 3)`` of the polyline ``points``, the
    polyline without repeats (its knots), their arc lengths and the samples'."""
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-12
    knots = points[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    n = max(int(math.ceil(s[-1] / ds - 1e-9)), 1)
    grid = np.linspace(0.0, s[-1], n + 1)
    path = np.stack([np.interp(grid, s, knots[:, c]) for c in range(3)], axis=1)
    return path, knots, s, grid


def _reference_speed(ref: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The reference's speed ``|xdot|`` at the path's arc lengths ``grid`` (its largest where
    it rests at one place)."""
    x, v = ref[:, :3], np.linalg.norm(ref[:, 3:6], axis=1)
    step = np.linalg.norm(np.diff(x, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    # one value per distinct arc length: the largest speed the reference has there
    starts = np.flatnonzero(np.concatenate([[True], step > 1e-12]))
    return np.interp(grid, s[starts], np.maximum.reduceat(v, starts))


def _curvature(knots_s: np.ndarray, knots: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Curvature (1/m) along the polyline: each knot's turning angle over the mean of its two
    chords, the larger of the two knots around each point of ``grid``."""
    if len(knots) < 3:
        return np.zeros(len(grid))
    d = np.diff(knots, axis=0)
    n = np.linalg.norm(d, axis=1)
    u = d / n[:, None]
    cos = np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)
    kappa = np.zeros(len(knots))
    kappa[1:-1] = np.arccos(cos) / (0.5 * (n[:-1] + n[1:]))
    idx = np.clip(np.searchsorted(knots_s, grid, side="right"), 1, len(knots) - 1)
    return np.maximum(kappa[idx - 1], kappa[idx])


def prepare(
    env,
    seed: int,
    limit_s: float | None = None,
    ds: float = 0.002,
    levels: int = DEFAULT_LEVELS,
    substeps: int | None = None,
    cut: float = DEFAULT_CUT,
) -> OracleProblem:
    """Reset ``env`` with ``seed`` and compute the episode's path, joints and clearance table.

    Parameters
    ----------
    env : gymnasium.Env
        A DrawLetter env (shielded or not: its ``unwrapped`` is read).
    seed : int
        The reset seed (it draws the episode's people).
    limit_s : float, optional
        Time limit (s); default the env's episode time (``max_episode_time``, 10 s for v1).
    ds : float
        Largest path interval (m).
    levels : int
        Speed levels per ``a_max dt`` (>= 1).
    substeps : int, optional
        Checked intervals per control step; default ``max(robot.substeps, 4)``.
    cut : float
        Clearances are exact up to this (m); ``solve`` takes margins up to it.

    Returns
    -------
    OracleProblem

    Raises
    ------
    SafeShieldError
        Not a DrawLetter env, or no time limit.
    ConfigError
        A bad ``ds``, ``levels``, ``substeps``, ``cut`` or ``limit_s``.
    """
    from safeshield_env.envs.draw_letter import DrawLetterEnv

    u = env.unwrapped
    if not isinstance(u, DrawLetterEnv):
        raise SafeShieldError(
            f"the oracle needs a DrawLetter env (SafeShield/DrawLetter-v1), got {type(u).__name__}"
        )
    if not (ds > 0 and 1 <= levels <= MAX_LEVELS and cut > 0):
        raise ConfigError(
            f"need ds > 0, 1 <= levels <= {MAX_LEVELS}, cut > 0; got {ds}, {levels}, {cut}"
        )
    n_sub = max(int(u.cfg.robot.substeps), 4) if substeps is None else int(substeps)
    if n_sub < 1:
        raise ConfigError(f"substeps must be >= 1, got {substeps}")
    limit = u.cfg.episode_time if limit_s is None else float(limit_s)
    if limit is None or not (limit > 0 and math.isfinite(limit)):
        raise ConfigError(f"the oracle needs a finite time limit > 0 (s), got {limit!r}")
    env.reset(seed=int(seed))
    dt = float(u.dt)
    robot = u.robot_config
    ref = np.asarray(u.task.ref, dtype=float)
    path, knots, knots_s, grid = _resample(ref[:, :3], ds)
    v_ref = _reference_speed(ref, grid)
    kappa = _curvature(knots_s, knots, grid)
    with np.errstate(divide="ignore"):
        v_turn = np.sqrt(robot.a_max / kappa)
    v_robot = np.maximum(v_ref, np.minimum(robot.v_max, v_turn))
    qs, enc = u.robot_model.predict_plan(u.joint_positions(), path)
    # interval j (samples j -> j + 1) is enclosure j + 1; the first also holds q0 -> q(sample 0)
    la, lb, lr = enc.a[1:].copy(), enc.b[1:].copy(), enc.radius[1:].copy()
    steps = int(round(limit / dt))
    n_inst = steps * n_sub + 1
    body = u.people.body
    if body is None:
        table = np.full((n_inst, len(la)), np.inf)
        body_step = 0.0
    else:
        times = np.arange(n_inst) * (dt / n_sub) + float(u.time)
        poses = body.poses_between(times)
        seg = np.ascontiguousarray(poses.segments, dtype=float)
        pr = np.array([p.radius for p in body.parts], dtype=float)
        table = _clearance_table(la, lb, lr, seg, pr, float(cut))
        # the start posture q0 -> q(sample 0) belongs to the first interval
        first = _clearance_table(
            np.ascontiguousarray(enc.a[:1]),
            np.ascontiguousarray(enc.b[:1]),
            np.ascontiguousarray(enc.radius[:1]),
            seg,
            pr,
            float(cut),
        )
        table[:, 0] = np.minimum(table[:, 0], first[:, 0])
        kp = poses.keypoints
        body_step = (
            float(np.linalg.norm(np.diff(kp, axis=0), axis=-1).max()) if len(kp) > 1 else 0.0
        )
    # per control step: the smallest over its n_sub + 1 instants
    inner = table[:-1].reshape(steps, n_sub, -1).min(axis=1)
    per_step = np.minimum(inner, table[n_sub::n_sub])
    return OracleProblem(
        path=path,
        ds=float(grid[1] - grid[0]) if len(grid) > 1 else float(ds),
        joints=qs,
        clearance=per_step,
        v_ref=v_ref,
        v_robot=v_robot,
        dt=dt,
        a_max=float(robot.a_max),
        v_max=float(robot.v_max),
        ref_duration=float(u.task.ref_duration),
        limit_s=steps * dt,
        substeps=n_sub,
        levels=int(levels),
        cut=float(cut),
        body_step=body_step,
    )


# ------------------------------------------------------------------------------ the search


@jit
def _search(steps, n_pos, cap_reach, jof, next_blk, m):
    """Reachability over (control step, grid position, speed level).

    ``R[t, i]`` has bit ``k`` set when at step ``t`` the arm can be at position ``i`` (of
    ``0 .. n_pos``) with speed level ``k``. A step from ``(i, k)`` to ``(i + k + k', k')`` with
    ``|k' - k| <= m``, moving at level ``max(k, k')``, needs ``cap_reach[max(k, k'), i] >= i +
    k + k'`` (the cap allows that level on every grid interval it passes) and
    ``next_blk[t, jof[i]] > jof[i + k + k']`` (no blocked path interval from its start to its
    end). Returns ``R`` and the first step at which ``(n_pos, 0)`` is reached (-1: none within
    ``steps``)."""
    n_k = cap_reach.shape[0]
    reach = np.zeros((steps + 1, n_pos + 1), dtype=np.int64)
    reach[0, 0] = 1
    top = 0  # the farthest position reached so far
    one = np.int64(1)
    for t in range(steps):
        cur = reach[t]
        nxt = reach[t + 1]
        new_top = top
        for i in range(top + 1):
            bits = cur[i]
            if bits == 0:
                continue
            blk = next_blk[t, jof[i]]
            for k in range(n_k):
                if (bits >> k) & one == 0:
                    continue
                lo = max(k - m, 0)
                hi = min(k + m, n_k - 1)
                for k2 in range(lo, hi + 1):
                    if k == 0 and k2 == 0:
                        nxt[i] |= one
                        continue
                    i2 = i + k + k2
                    if i2 > n_pos:
                        break
                    kk = k if k > k2 else k2
                    if cap_reach[kk, i] < i2:
                        break  # higher levels pass fewer intervals and end farther
                    if blk <= jof[i2]:
                        break  # farther ends are blocked too
                    nxt[i2] |= one << k2
                    if i2 > new_top:
                        new_top = i2
        top = new_top
        if nxt[n_pos] & one:
            return reach, t + 1
    return reach, -1


@jit
def _backtrack(reach, t_end, i_end, k_end, cap_reach, jof, next_blk, m):
    """Positions and speed levels ``(t_end + 1,)`` of one schedule ending at ``(i_end,
    k_end)`` at step ``t_end`` (the transitions of ``_search``, backwards)."""
    n_k = cap_reach.shape[0]
    one = np.int64(1)
    pos = np.empty(t_end + 1, dtype=np.int64)
    lev = np.empty(t_end + 1, dtype=np.int64)
    i2, k2 = i_end, k_end
    pos[t_end], lev[t_end] = i2, k2
    for t in range(t_end - 1, -1, -1):
        found = False
        i = i2
        k = 0
        for k in range(max(k2 - m, 0), min(k2 + m, n_k - 1) + 1):
            if k == 0 and k2 == 0:
                if reach[t, i2] & one:
                    found = True
                    i = i2
                    break
                continue
            i = i2 - k - k2
            if i < 0 or (reach[t, i] >> k) & one == 0:
                continue
            kk = k if k > k2 else k2
            if cap_reach[kk, i] < i2 or next_blk[t, jof[i]] <= jof[i2]:
                continue
            found = True
            break
        if not found:
            pos[0] = -1
            return pos, lev
        pos[t], lev[t] = i, k
        i2, k2 = i, k
    return pos, lev


def _next_blocked(blocked: np.ndarray) -> np.ndarray:
    """Per step, for every interval ``j`` the first blocked interval ``>= j`` (``J``: none);
    shape ``(steps, J + 1)``."""
    steps, n_j = blocked.shape
    idx = np.where(blocked, np.arange(n_j)[None, :], n_j)
    out = np.full((steps, n_j + 1), n_j, dtype=np.int64)
    out[:, :n_j] = np.minimum.accumulate(idx[:, ::-1], axis=1)[:, ::-1]
    return out


def _cap_reach(levels_at: np.ndarray, n_k: int) -> np.ndarray:
    """``out[k, i]``: the first grid interval ``>= i`` whose cap is below level ``k`` (the
    positions ``<= out[k, i]`` are reachable from ``i`` at level ``k``)."""
    n = len(levels_at)
    out = np.empty((n_k, n + 1), dtype=np.int64)
    ar = np.arange(n)
    for k in range(n_k):
        idx = np.where(levels_at < k, ar, n)
        out[k, :n] = np.minimum.accumulate(idx[::-1])[::-1]
        out[k, n] = n
    return out


def solve(problem: OracleProblem, margin: float = 0.0, speed_cap: str = "robot") -> OracleResult:
    """The fastest schedule of ``problem`` keeping ``margin`` (m) under ``speed_cap``.

    Parameters
    ----------
    problem : OracleProblem
        From [`prepare`][policies.oracle.prepare].
    margin : float
        Clearance (m) kept from every body part while the arm moves (``<= problem.cut``).
    speed_cap : {"robot", "reference"}
        The speed cap (module docstring).

    Returns
    -------
    OracleResult

    Raises
    ------
    ConfigError
        An unknown ``speed_cap`` or a negative margin (or one above ``problem.cut``).
    """
    _check_cap(speed_cap)
    margin = _check_margin(margin, problem.cut)
    p, m = problem, problem.levels
    dv = p.a_max * p.dt / m
    dpos = 0.5 * dv * p.dt  # grid position step (m)
    # at rest, the positions reached are even (a step moves k + k' from level k to k')
    n_pos = 2 * max(int(math.ceil(p.length / (2 * dpos) - 1e-9)), 1)
    s = np.arange(n_pos + 1) * dpos
    n_j = p.clearance.shape[1]
    jof = np.minimum((s / p.ds).astype(np.int64), n_j - 1)
    grid = np.arange(len(p.path)) * p.ds
    cap = np.interp(np.minimum(s, p.length), grid, p.cap(speed_cap))
    k_max = int(math.floor(p.v_max / dv + 1e-9))
    if k_max > 62:
        raise ConfigError(f"v_max / dv = {k_max} speed levels: at most 62 (fewer levels)")
    # rounded up, at least one level (a cap of 0, where the reference rests, would end the path)
    cap_levels = np.clip(np.ceil(np.maximum(cap[:-1], cap[1:]) / dv - 1e-9), 1, k_max)
    cap_reach = _cap_reach(cap_levels.astype(np.int64), k_max + 1)
    next_blk = _next_blocked(p.clearance < margin)
    steps = p.steps
    reach, arrival = _search(steps, n_pos, cap_reach, jof, next_blk, m)
    if arrival >= 0 and max(arrival * p.dt, p.ref_duration) <= p.limit_s + 1e-9:
        t_end, i_end = arrival, n_pos
        time_s = max(arrival * p.dt, p.ref_duration)
        complete = True
    else:
        complete, time_s, t_end = False, p.limit_s, steps if arrival < 0 else arrival
        i_end = int(np.flatnonzero(reach[t_end]).max())
    bits = int(reach[t_end, i_end])
    k_end = 0 if complete else (bits & -bits).bit_length() - 1  # its lowest level
    pos, lev = _backtrack(reach, t_end, i_end, k_end, cap_reach, jof, next_blk, m)
    if pos[0] != 0:  # pragma: no cover - the search's own transitions
        raise RuntimeError("oracle: no schedule found backwards")
    n_out = int(math.ceil(time_s / p.dt - 1e-9)) if complete else steps
    if n_out + 1 > len(pos):  # at rest at the end until the reference is over
        pos = np.concatenate([pos, np.full(n_out + 1 - len(pos), pos[-1])])
        lev = np.concatenate([lev, np.zeros(n_out + 1 - len(lev), dtype=lev.dtype)])
    fraction = np.minimum(pos * dpos / p.length, 1.0)
    return OracleResult(
        complete=complete,
        time_s=float(time_s),
        progress=1.0 if complete else float(fraction[-1]),
        schedule=fraction,
        margin=margin,
        speed_cap=speed_cap,
        speed=lev * dv,
        path_length=p.length,
        body_step=p.body_step,
        arrival_s=arrival * p.dt if arrival >= 0 else float("nan"),
    )


def oracle_episode(
    env,
    seed: int,
    margin: float = 0.0,
    speed_cap: str = "robot",
    limit_s: float | None = None,
) -> OracleResult:
    """The ceiling of the episode ``env.reset(seed=seed)`` starts (module docstring).

    Parameters
    ----------
    env : gymnasium.Env
        A DrawLetter env (``SafeShield/DrawLetter-v1``, shielded or not); it is reset with
        ``seed``.
    seed : int
        The reset seed: it fixes the episode's people.
    margin : float
        Clearance (m) kept from every body part while the arm moves.
    speed_cap : {"robot", "reference"}
        ``"reference"``: never faster than the reference at that point of the path;
        ``"robot"``: up to ``min(v_max, sqrt(a_max / curvature))``, never below the reference.
    limit_s : float, optional
        Time limit (s); default the env's episode time (10 s for v1).

    Returns
    -------
    OracleResult

    Raises
    ------
    SafeShieldError
        Not a DrawLetter env.
    ConfigError
        An unknown ``speed_cap`` or a negative margin.

    Examples
    --------
    >>> import gymnasium as gym
    >>> env = gym.make("SafeShield/DrawLetter-v1", letter="M", human_motion=None)
    >>> oracle_episode(env, seed=0, speed_cap="reference").complete
    True
    """
    _check_cap(speed_cap)
    margin = _check_margin(margin)
    problem = prepare(env, seed, limit_s=limit_s, cut=max(DEFAULT_CUT, margin + 0.05))
    return solve(problem, margin, speed_cap)

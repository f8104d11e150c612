"""Cleaning recorded human motion: marker-glitch rejection and a zero-phase low-pass filter.

Optical motion capture now and then loses or mislabels a marker; the exported segment position
then jumps by centimetres for a few frames and jumps back. In the shared Vicon files
(``CollaborativeHammering_0``, ``HumanRobotHandover_0``) the right wrist, the head and the
pelvis jump by 4-11 cm for 1-15 frames, which the playback spline turns into accelerations of
1,100-2,300 m/s^2 that no human produces. BVH positions come from forward kinematics of joint
angles, whose frame-to-frame jitter the chain carries out to the wrist (median second
difference 10-18 m/s^2 at 120 Hz in the shared CMU files).

``clean_keypoints`` (which [`load_motion`][safeshield_env.human.loaders.load_motion] applies to
Vicon and BVH files before it fills their lost samples) runs, per keypoint:

1. **Glitch rejection** (``outliers``). A *jump* is found by a Hampel test on the frame-to-frame
   displacement ``d_k = x_{k+1} - x_k``: with ``m_k`` the running (per-axis) median of ``d``
   over ``window_s``, ``e_k = |d_k - m_k|`` and the running scale ``s_k = 1.4826 median(e)``
   over the same window, ``k`` is a jump when ``e_k > n_sigma * s_k`` **and**
   ``e_k > jump_accel * dt^2``. The second test keeps the Hampel test from firing on
   millimetre noise while the body is still (``s_k`` is then tiny); the first keeps it from
   firing on fast but smooth motion. A *glitch* is the run of samples the jump displaced: from
   the sample after the jump until the accumulated excess displacement
   ``sum_{i=j}^{k} (d_i - m_i)`` is back below ``return_fraction`` of the jump (the marker came
   back), for at most ``max_glitch_s``. A jump that does not come back in that time (a
   permanent offset: nothing to restore) rejects only the two samples on either side of it, so
   the step is spread over three frames before the low-pass; near the ends of a run of valid
   samples (a gap or the clip's end) the displaced part is rejected up to that end. Samples
   within ``gap_margin_s`` of a lost one are rejected too: a marker fades in and out of view,
   and the reconstruction next to a gap is the least reliable (in ``CollaborativeHammering_0``
   the frames around the pelvis's 9-frame gap still gave it 26 m/s^2 after the low-pass, 2.7
   with the 50 ms margin).
2. **Filling** of the rejected and the lost samples together
   (``safeshield_env.human.loaders._common.fill_gaps``: monotone cubic, relative to the
   nearest ancestor keypoint, so a wrist keeps moving with its elbow).
3. **Low-pass** (``cutoff_hz``), on a uniform time grid: a Butterworth filter of ``order`` run
   forwards and backwards (``scipy.signal.sosfiltfilt``): zero phase, so the filtered
   motion does not lag the recording. Two passes attenuate twice, so the design frequency is
   raised until the *pair* of passes is -3 dB at ``cutoff_hz`` (Winter, *Biomechanics and
   Motor Control of Human Movement*, 4th ed., 2009, Sec. 3.4.4:
   ``C = (2^(1/2) - 1)^(1/(2 order))``, here applied to the pre-warped digital frequency, so
   the figure is exact). 8 Hz keeps human limb motion (Winter: 6 Hz for walking; 6-12 Hz is
   the usual range for upper limbs) and removes the frame-to-frame jitter; Winter's residual
   analysis (``residual_cutoff``) gives 6.5-8 Hz for the shared Vicon limbs
   (``/work/notes/motion_stats.md`` has the figures, and the peaks at other cutoffs).

What this does not do: it does not correct slow marker drift or a segment that is mislabelled
for longer than ``max_glitch_s``, and the low-pass lowers true peaks of very abrupt motion
(impacts) along with the noise. The shield's guarantee concerns the motion as played back,
which is the cleaned one; ``safeshield_env.human.stats`` measures that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import binary_dilation, median_filter
from scipy.signal import butter, sosfiltfilt

from safeshield_env.config import require
from safeshield_env.errors import MotionFileError
from safeshield_env.human.loaders._common import fill_gaps
from safeshield_env.human.motion import HumanMotion

__all__ = [
    "CleaningReport",
    "HumanFilterConfig",
    "clean_keypoints",
    "clean_motion",
    "find_glitches",
    "lowpass",
    "residual_cutoff",
]

# Scale of a normal distribution's median absolute deviation.
_MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class HumanFilterConfig:
    """How recorded (Vicon, BVH) motions are cleaned; see the module docstring.

    Attributes
    ----------
    outliers : bool
        Reject marker glitches and fill them again.
    cutoff_hz : float or None
        -3 dB frequency of the zero-phase low-pass (Hz); ``None``: no low-pass. Must lie below
        the Nyquist frequency of the recording (checked when a motion is cleaned).
    order : int
        Butterworth order of each of the two passes.
    window_s : float
        Length (s) of the running median and scale of the Hampel test.
    n_sigma : float
        Hampel threshold in robust standard deviations.
    jump_accel : float
        Smallest one-frame departure from the running median motion that counts as a jump,
        as the acceleration it would take, ``e_k / dt^2`` (m/s^2): 300 m/s^2 is 3 cm at
        100 Hz, 2.1 cm at 120 Hz, well above any limb's (paper Table I: hand 189 m/s^2).
    max_glitch_s : float
        Longest glitch (s); a jump not undone within it is a permanent offset.
    return_fraction : float
        A glitch ends when the accumulated excess displacement is below this fraction of the
        jump.
    gap_margin_s : float
        Samples this close (s) to a lost one are filled too (with ``outliers``).
    """

    outliers: bool = True
    cutoff_hz: float | None = 8.0
    order: int = 2
    window_s: float = 0.2
    n_sigma: float = 6.0
    jump_accel: float = 300.0
    max_glitch_s: float = 0.3
    return_fraction: float = 0.2
    gap_margin_s: float = 0.05

    def __post_init__(self) -> None:
        if self.cutoff_hz is not None:
            ok = math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0
            require(ok, "cutoff_hz", f"must be a number > 0 or null, got {self.cutoff_hz!r}")
        require(1 <= self.order <= 8, "order", f"must be an integer in [1, 8], got {self.order}")
        for name in ("window_s", "n_sigma", "jump_accel", "max_glitch_s"):
            value = getattr(self, name)
            require(
                math.isfinite(value) and value > 0, name, f"must be a number > 0, got {value!r}"
            )
        rf = self.return_fraction
        require(0 < rf < 1, "return_fraction", f"must be in (0, 1), got {rf!r}")
        gm = self.gap_margin_s
        require(math.isfinite(gm) and gm >= 0, "gap_margin_s", f"must be >= 0, got {gm!r}")


@dataclass(frozen=True)
class CleaningReport:
    """What ``clean_keypoints`` changed.

    Attributes
    ----------
    rejected : dict of str to int
        Samples rejected as glitches (and filled again) per keypoint.
    glitches : dict of str to int
        Jumps found per keypoint (a glitch that comes back counts once).
    trimmed : dict of str to int
        Samples next to lost ones filled too (``gap_margin_s``), per keypoint.
    cutoff_hz : float or None
        The low-pass applied, if any.
    resampled : bool
        Whether the motion had to be resampled onto a uniform grid first.
    """

    rejected: dict[str, int] = field(default_factory=dict)
    glitches: dict[str, int] = field(default_factory=dict)
    trimmed: dict[str, int] = field(default_factory=dict)
    cutoff_hz: float | None = None
    resampled: bool = False

    @property
    def total_rejected(self) -> int:
        """Samples rejected as glitches, over all keypoints."""
        return sum(self.rejected.values())

    @property
    def total_trimmed(self) -> int:
        """Samples next to lost ones filled too, over all keypoints."""
        return sum(self.trimmed.values())


def _odd(n: int) -> int:
    return max(3, n | 1)


def find_glitches(x: np.ndarray, dt: float, config: HumanFilterConfig) -> tuple[np.ndarray, int]:
    """Samples of one keypoint displaced by marker glitches.

    Runs of valid samples between lost ones (NaN rows) are tested separately. A jump that is
    not undone within ``max_glitch_s`` but is that close to the end of its run rejects the
    samples up to the gap or the clip's end (a marker drifting off before it is lost); one that
    close to the start of its run rejects the samples before it (a marker found again at a
    wrong place first); any other is a permanent offset (the two samples beside it).

    Parameters
    ----------
    x : ndarray, shape (T, 3)
        Positions, uniformly sampled; NaN rows are lost samples.
    dt : float
        Sample period (s).
    config : HumanFilterConfig
        Test parameters.

    Returns
    -------
    rejected : ndarray of bool, shape (T,)
        True for (valid) samples to fill again.
    jumps : int
        Number of jumps found.
    """
    valid = ~np.isnan(x).any(axis=1)
    bad = np.zeros(x.shape[0], dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], valid.astype(np.int8), [0]])))
    jumps = 0
    for start, stop in zip(edges[::2], edges[1::2]):
        run_bad, n = _glitches_in_run(x[start:stop], dt, config)
        bad[start:stop] = run_bad
        jumps += n
    return bad, jumps


def _glitches_in_run(x: np.ndarray, dt: float, config: HumanFilterConfig) -> tuple[np.ndarray, int]:
    n = x.shape[0]
    bad = np.zeros(n, dtype=bool)
    if n < 4:
        return bad, 0
    d = np.diff(x, axis=0)
    w = _odd(int(round(config.window_s / dt)))
    # "mirror": at the ends of a run the window holds the last value once (with "nearest" it
    # would fill half the window, and a jump into a gap would be its own median).
    med = median_filter(d, size=(w, 1), mode="mirror")
    excess = d - med
    e = np.linalg.norm(excess, axis=1)
    scale = _MAD_TO_SIGMA * median_filter(e, size=w, mode="mirror")
    jump = (e > config.n_sigma * scale) & (e > config.jump_accel * dt * dt)
    max_len = max(1, int(round(config.max_glitch_s / dt)))
    jumps = 0
    k = 0
    while k < d.shape[0]:
        if not jump[k]:
            k += 1
            continue
        jumps += 1
        cum = np.cumsum(excess[k : k + max_len + 1], axis=0)
        left = np.linalg.norm(cum, axis=1)
        # Back when the displacement has faded below return_fraction of the jump, or when a
        # jump undoes at least half of it (the marker snaps back while the limb moves on).
        snap = jump[k : k + max_len + 1] & (left < 0.5 * e[k])
        back = np.flatnonzero((left < config.return_fraction * e[k]) | snap)
        back = back[back > 0]
        if back.size:
            end = k + int(back[0])  # d[end] brings the marker back: x[end + 1] is good again
            bad[k + 1 : end + 1] = True
            k = end + 1
            continue
        if n - 1 - k <= max_len:
            bad[k + 1 :] = True  # displaced until the run ends
            break
        if k < max_len:
            bad[: k + 1] = True  # displaced since the run began
        else:
            bad[k : k + 2] = True  # a permanent offset: spread the step
        k += 1
    return bad, jumps


def _design_frequency(cutoff_hz: float, fs: float, order: int) -> float:
    # -3 dB of the forward-backward pair at cutoff_hz: |H|^4 = 1/2 with the bilinear
    # Butterworth |H|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi fd/fs))^(2 order)).
    c = (math.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    return fs / math.pi * math.atan(math.tan(math.pi * cutoff_hz / fs) / c)


def lowpass(x: np.ndarray, fs: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` along axis 0, -3 dB at ``cutoff_hz``.

    Parameters
    ----------
    x : ndarray, shape (T, ...)
        Uniformly sampled signal.
    fs : float
        Sample rate (Hz).
    cutoff_hz : float
        -3 dB frequency of the forward and backward passes together (Hz), below ``fs / 2``.
    order : int
        Butterworth order of each pass.

    Raises
    ------
    MotionFileError
        If ``cutoff_hz`` is not below the Nyquist frequency or its corrected design
        frequency is not.
    """
    fd = _design_frequency(cutoff_hz, fs, order) if cutoff_hz < fs / 2 else math.inf
    if not fd < fs / 2:
        raise MotionFileError(
            f"human_filter.cutoff_hz: {cutoff_hz} Hz is too high for a recording at {fs:g} Hz "
            f"(must be below the Nyquist frequency, {fs / 2:g} Hz)"
        )
    sos = butter(order, fd, btype="low", fs=fs, output="sos")
    n = x.shape[0]
    if n < 2:
        return np.array(x, dtype=float)
    # Odd extension at the ends (scipy's default) keeps position and velocity there.
    padlen = min(3 * (2 * len(sos) + 1), n - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def residual_cutoff(
    x: np.ndarray, fs: float, cutoffs: np.ndarray | None = None, order: int = 2
) -> tuple[float, np.ndarray, np.ndarray]:
    """Winter's residual analysis: the cutoff that passes as much noise as it removes signal.

    The residual ``R(f)`` (RMS distance between ``x`` and its low-pass at ``f``) falls with
    ``f`` and becomes a straight line where only (white) noise is left; that line, fitted over
    ``[0.2 fs, 0.4 fs]`` and extended to ``f = 0``, estimates the noise RMS, and the chosen cutoff
    is the lowest ``f`` whose residual is at most it (Winter 2009, Sec. 3.4.4.3).

    Parameters
    ----------
    x : ndarray, shape (T, 3)
        Uniformly sampled positions.
    fs : float
        Sample rate (Hz).
    cutoffs : ndarray, optional
        Cutoffs to try (Hz); default 1 Hz to 0.4 fs in 0.5 Hz steps.
    order : int
        Butterworth order per pass.

    Returns
    -------
    cutoff : float
        The chosen cutoff (Hz); NaN if no tried cutoff is low enough.
    cutoffs, residuals : ndarray
        The curve ``R(f)`` (m).
    """
    f = np.arange(1.0, 0.4 * fs, 0.5) if cutoffs is None else np.asarray(cutoffs, dtype=float)
    r = np.array(
        [np.sqrt(np.mean(np.sum((x - lowpass(x, fs, fc, order)) ** 2, axis=1))) for fc in f]
    )
    tail = (f >= 0.2 * fs) & (f <= 0.4 * fs)
    if tail.sum() < 2:
        return float("nan"), f, r
    _, noise = np.polyfit(f[tail], r[tail], 1)
    below = np.flatnonzero(r <= noise)
    return (float(f[below[0]]) if below.size else float("nan")), f, r


def _uniform(
    t: np.ndarray, keypoints: dict[str, np.ndarray]
) -> tuple[np.ndarray, dict[str, np.ndarray], bool]:
    dt = np.diff(t)
    step = float(np.median(dt))
    if np.all(np.abs(dt - step) <= 1e-6 * step):
        return t, keypoints, False
    n = int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1
    tu = t[0] + step * np.arange(n)
    kps = {k: PchipInterpolator(t, a, axis=0)(tu) for k, a in keypoints.items()}
    return tu, kps, True


def clean_keypoints(
    t: np.ndarray,
    keypoints: dict[str, np.ndarray],
    config: HumanFilterConfig | None,
    where: str,
) -> tuple[np.ndarray, dict[str, np.ndarray], CleaningReport | None]:
    """Reject glitches, fill lost samples and low-pass every keypoint of a recorded motion.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Sample times; after filling, resampled onto a uniform grid (monotone cubic) if they
        are not uniform and a low-pass is asked for.
    keypoints : dict of str to ndarray, shape (T, 3)
        Positions (m); NaN rows are lost samples, filled by
        ``safeshield_env.human.loaders._common.fill_gaps`` together with the rejected ones.
    config : HumanFilterConfig or None
        What to do; ``None``: only fill lost samples.
    where : str
        The source, for messages.

    Returns
    -------
    t, keypoints, report
        Cleaned, NaN-free motion (``t`` loses end frames where a root keypoint is lost or
        rejected there) and what was changed (``None`` without ``config``).
    """
    t = np.asarray(t, dtype=float)
    kps = {k: np.array(a, dtype=float) for k, a in keypoints.items()}
    rejected: dict[str, int] = {}
    glitches: dict[str, int] = {}
    trimmed: dict[str, int] = {}
    if config is not None and config.outliers:
        dt = float(np.median(np.diff(t)))
        margin = int(round(config.gap_margin_s / dt))
        for name, a in kps.items():
            bad, jumps = find_glitches(a, dt, config)
            rejected[name], glitches[name] = int(bad.sum()), jumps
            lost = np.isnan(a).any(axis=1)
            near = np.zeros_like(lost)
            if margin and lost.any():
                near = binary_dilation(lost, iterations=margin) & ~lost & ~bad
            trimmed[name] = int(near.sum())
            a[bad | near] = np.nan
    if any(np.isnan(a).any() for a in kps.values()):
        t, kps = fill_gaps(t, kps, where)
    if config is None:
        return t, kps, None
    resampled = False
    if config.cutoff_hz is not None:
        t, kps, resampled = _uniform(t, kps)
        fs = 1.0 / float(t[1] - t[0])
        kps = {k: lowpass(a, fs, config.cutoff_hz, config.order) for k, a in kps.items()}
    return t, kps, CleaningReport(rejected, glitches, trimmed, config.cutoff_hz, resampled)


def clean_motion(
    motion: HumanMotion, config: HumanFilterConfig
) -> tuple[HumanMotion, CleaningReport]:
    """``clean_keypoints`` of an already loaded (gap-free) motion, e.g. a ``.npz``.

    ``load_motion`` cleans Vicon and BVH files itself, before their lost samples are filled
    (so a glitch that runs into a gap is found) and before the change to the human frame.
    """
    t, kps, report = clean_keypoints(motion.t, motion.keypoints, config, motion.source)
    assert report is not None
    return HumanMotion(t=t, keypoints=kps, source=motion.source, loop=motion.loop), report

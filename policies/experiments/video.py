"""Videos of episodes (``safeshield reproduce --video``, ``safeshield demo --video``).

:func:`episode_video` gives the per-step hook of :func:`safeshield_env.rollout.run_episodes`
that writes one H.264 MP4 (imageio's ffmpeg plugin, the binary shipped in the
``imageio-ffmpeg`` wheel) of the episode, headless. Every ``every``-th control step (and the
last) the env's PyBullet scene (robot, the human's capsules) is rendered through
:meth:`safeshield_env.sim.Simulation.render` and the sets are painted onto the frame, with the
same :class:`~safeshield_env.sim.camera.Camera`, as translucent shaded silhouettes with an
outline (PyBullet's CPU renderer ignores alpha, so they are not bodies in the scene; they are
drawn over it, not occluded by it):

* orange, **reachable**: the shield's human capsules of the next control interval
  (``[now - stamp, now - stamp + dt]`` after the latest measurement), per body part the
  smallest capsule among the part's human models, which contains what the verifier rejects
  (the robot must miss at least one model's capsule). Taken from the env's
  :class:`~safeshield_env.shield.ShieldWrapper` (``verifier.reachable``); without a shield
  from the ``default`` shield preset, i.e. what that shield would check;
* blue, **expected**: with a via-point planner (:class:`~policies.hsmm_mpc.HSMMMPCPolicy`
  with ``via_points``) the expected arm occupancy it plans around, at its via-point steps;
  otherwise the shield config's expected occupancy of the next interval.

Also drawn: the tracking reference (grey), the EE's path so far (green), a caption and, on
steps whose proposal the shield replaced, an orange frame. With no video asked for nothing here
runs (:func:`episode_video` returns the given hook unchanged).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from safeshield_env.envs.layout import OBS
from safeshield_env.errors import SafeShieldError
from safeshield_env.geometry import Capsule
from safeshield_env.human.sensor import Measurement
from safeshield_env.rollout import Step
from safeshield_env.shield.config import HUMAN_MODELS, ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.wrapper import shield_of
from safeshield_env.sim.camera import Camera

#: The videos' camera: robot, letter and human from the human's side; 640 x 480 (multiples of
#: 16, H.264's macro block).
VIDEO_CAMERA = Camera(
    eye=(2.2, -1.1, 1.2), target=(0.75, 0.2, 0.5), fov_deg=42.0, width=640, height=480
)
#: Render every this many control steps (60 Hz control: a 30 fps video in real time).
EVERY = 2
REACHABLE_RGB = (255, 140, 0)
EXPECTED_RGB = (30, 90, 235)
REFERENCE_RGB = (150, 150, 150)
PATH_RGB = (20, 150, 60)
#: Opacity of the reachable / expected sets at their thickest (through a capsule's axis).
REACHABLE_ALPHA, EXPECTED_ALPHA = 0.5, 0.3

Hook = Callable[[Step], Any]


def smallest_part_capsules(occupancy: HumanOccupancy, m: Measurement, ta: float, tb: float):
    """Per body part, the smallest capsule over ``[ta, tb]`` among the part's human models:
    a :class:`Capsule` of batch ``(P,)`` (it contains every point the robot must avoid)."""
    caps = occupancy.model_capsules(m, np.array(ta), np.array(tb))
    best: Capsule | None = None
    for i, name in enumerate(HUMAN_MODELS):
        if name not in caps:
            continue
        c = caps[name]
        use = occupancy.part_models[:, i]
        if best is None:
            best = Capsule(c.a, c.b, np.where(use, c.radius, np.inf))
            continue
        take = use & (c.radius < best.radius)
        best = Capsule(
            np.where(take[:, None], c.a, best.a),
            np.where(take[:, None], c.b, best.b),
            np.where(take, c.radius, best.radius),
        )
    return best


def paint(frame: np.ndarray, coverage: np.ndarray, rgb: tuple[int, int, int], alpha: float) -> None:
    """Blend ``rgb`` into the float image ``frame`` ``(H, W, 3)`` (in place) with opacity
    ``alpha * coverage``, and outline the covered region (covered pixels with an uncovered
    4-neighbour)."""
    m = coverage > 0
    if not np.any(m):
        return
    a = (alpha * coverage[m])[:, None]
    frame[m] = frame[m] * (1.0 - a) + np.asarray(rgb, float) * a
    inner = m.copy()
    inner[1:] &= m[:-1]
    inner[:-1] &= m[1:]
    inner[:, 1:] &= m[:, :-1]
    inner[:, :-1] &= m[:, 1:]
    frame[m & ~inner] = rgb


class EpisodeVideo:
    """Per-step hook writing an MP4 of one episode (see the module notes for what it shows).

    Parameters
    ----------
    path : path
        The ``.mp4`` to write (folders are created).
    env : gymnasium.Env
        The env the episode runs in (shielded or not).
    policy : object, optional
        The policy; an :class:`~policies.hsmm_mpc.HSMMMPCPolicy` with via-points shows the
        expected occupancy it plans around.
    then : callable, optional
        Another per-step hook called first; its return value (end the episode) is returned.
    camera : Camera, optional
        Default :data:`VIDEO_CAMERA`.
    every : int
        Render every this many control steps (and the last one).
    title : str
        Caption prefix (e.g. ``"M C2 seed 0"``).
    """

    def __init__(
        self,
        path: str | Path,
        env: Any,
        policy: Any = None,
        then: Hook | None = None,
        camera: Camera | None = None,
        every: int = EVERY,
        title: str = "",
    ):
        import imageio.v2 as imageio

        if every < 1:
            raise SafeShieldError(f"video: every must be >= 1, got {every}")
        self.path = Path(path)
        self.env, self.policy, self.then = env, policy, then
        self.camera = camera if camera is not None else VIDEO_CAMERA
        self.every, self.title = int(every), title
        base = env.unwrapped
        shield = shield_of(env)
        if shield is not None:
            reach, expect = shield.verifier.reachable, shield.verifier.expected
        else:
            cfg = ShieldConfig.load("default")
            reach, expect = HumanOccupancy(cfg, "reachable"), HumanOccupancy(cfg, "expected")
        self.reachable, self.expected = reach, expect
        # the expected occupancy is drawn for a planner that plans around it (C2, C3)
        self.planner = policy if getattr(policy, "replanning", "none") != "none" else None
        fps = 1.0 / (base.dt * self.every)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._writer = imageio.get_writer(
                self.path,
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                quality=7,
                macro_block_size=16,
                ffmpeg_log_level="error",
            )
        except (ImportError, RuntimeError, OSError) as exc:
            raise SafeShieldError(
                f"video {self.path}: cannot open an H.264 writer ({exc})"
            ) from None
        self._ee: list[np.ndarray] = []
        self._ref_px = self.camera.project(base.ref[:, :3])[0]
        self.frames = 0

    def __call__(self, step: Step) -> Any:
        stop = self.then(step) if self.then is not None else None
        self._ee.append(np.array(step.obs[OBS["ee_pos"]], dtype=float))
        last = bool(stop) or step.terminated or step.truncated
        if step.t % self.every == 0 or last:
            self._writer.append_data(self.frame(step))
            self.frames += 1
        return stop

    def frame(self, step: Step) -> np.ndarray:
        """The rendered scene of ``step`` with the sets, paths and caption drawn on it."""
        from PIL import Image, ImageDraw

        base = step.env.unwrapped
        cam = self.camera
        img = base.sim.render(cam).astype(float)
        m = base.measurement
        expected_label = ""
        if m is not None:
            ta = max(base.time - m.stamp, 0.0)
            exp = None
            if self.planner is not None:
                exp = self.planner.expected_capsules(step.obs, np.asarray(self.planner.via_steps))
                steps = ", ".join(str(s) for s in self.planner.via_steps)
                expected_label = f"expected (planner, steps {steps})"
            else:
                exp = self.expected.capsules(m, np.array(ta), np.array(ta + base.dt))
                expected_label = "expected (next step)"
            reach = smallest_part_capsules(self.reachable, m, ta, ta + base.dt)
            # the (usually larger) expected sets first, the reachable ones on top
            for caps, rgb, alpha in (
                (exp, EXPECTED_RGB, EXPECTED_ALPHA),
                (reach, REACHABLE_RGB, REACHABLE_ALPHA),
            ):
                if caps is not None:
                    paint(img, cam.capsule_coverage(caps.a, caps.b, caps.radius), rgb, alpha)
        pil = Image.fromarray(img.astype(np.uint8))
        draw = ImageDraw.Draw(pil)
        draw.line([tuple(p) for p in self._ref_px.tolist()], fill=REFERENCE_RGB, width=2)
        if len(self._ee) > 1:
            ee_px = cam.project(np.asarray(self._ee))[0]
            draw.line([tuple(p) for p in ee_px.tolist()], fill=PATH_RGB, width=2)
        shield = step.info.get("shield", {})
        caption = f"{self.title}  t = {base.time:5.2f} s".strip()
        draw.text((8, 6), caption, fill=(0, 0, 0))
        y = 22
        for rgb, label in (
            (REACHABLE_RGB, "reachable (shield, next step)" if m is not None else ""),
            (EXPECTED_RGB, expected_label),
            (REFERENCE_RGB, "reference"),
            (PATH_RGB, "end effector"),
        ):
            if label:
                draw.rectangle((8, y + 2, 18, y + 10), fill=rgb)
                draw.text((24, y), label, fill=(0, 0, 0))
                y += 14
        if shield.get("intervened"):
            draw.rectangle((0, 0, cam.width - 1, cam.height - 1), outline=REACHABLE_RGB, width=4)
            draw.text((cam.width - 130, 6), "shield: fail-safe", fill=REACHABLE_RGB)
        return np.asarray(pil)

    def close(self) -> None:
        """Finish the file."""
        self._writer.close()


@contextlib.contextmanager
def episode_video(
    path: str | Path | None,
    env: Any,
    policy: Any = None,
    then: Hook | None = None,
    **kwargs: Any,
) -> Iterator[Hook | None]:
    """The per-step hook of an episode: ``then`` unchanged when ``path`` is None (no cost),
    else an :class:`EpisodeVideo` writing ``path`` around it, closed on exit."""
    if path is None:
        yield then
        return
    video = EpisodeVideo(path, env, policy=policy, then=then, **kwargs)
    try:
        yield video
    finally:
        video.close()


__all__ = ["VIDEO_CAMERA", "EpisodeVideo", "episode_video", "paint", "smallest_part_capsules"]

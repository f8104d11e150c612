"""Videos of episodes (``safeshield reproduce --video``, ``safeshield demo --video``).

``episode_video`` gives the per-step hook of [`safeshield_env.rollout.run_episodes`][]
that writes one H.264 MP4 (imageio's ffmpeg plugin, the binary shipped in the
``imageio-ffmpeg`` wheel) of the episode, headless. Every ``every``-th control step (and the
last) the env's PyBullet scene (robot, the human's capsules) is rendered through
``safeshield_env.sim.Simulation.render`` and the sets are painted onto the frame, with the
same ``safeshield_env.sim.camera.Camera``, as translucent shaded silhouettes with an
outline (PyBullet's CPU renderer ignores alpha, so they are not bodies in the scene; they are
drawn over it, not occluded by it):

* orange, **reachable**: the shield's human capsules of the next control interval
  (``[now - stamp, now - stamp + dt]`` after the latest measurement), per body part the
  smallest capsule among the part's human models, which contains what the verifier rejects
  (the robot must miss at least one model's capsule). Taken from the env's
  [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper] (``verifier.reachable``); without a shield
  from the ``default`` shield preset, i.e. what that shield would check;
* blue, **expected**: with a via-point planner ([`HSMMMPCPolicy`][policies.hsmm_mpc.HSMMMPCPolicy]
  with ``via_points``) the expected arm occupancy it plans around, at its via-point steps;
  otherwise the shield config's expected occupancy of the next interval.

Also drawn: the tracking reference (grey), the EE's path so far (green), a caption, the
shield's intervention and stop counter and, on steps whose proposal the shield replaced, an
orange frame. The scene shows floor, pedestal and the letter when the env was made with a
``render_mode`` (``safeshield_env.sim.scenery``). With no video asked for nothing here runs
(``episode_video`` returns the given hook unchanged).

Cost: every rendered frame is a CPU rendering of the scene plus the painted sets, far more
than a control step, so a cell with ``--video`` takes many times longer than without.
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
#: Opacity of the reachable / expected sets at their thickest (through a capsule's axis): low
#: enough that the body inside stays visible (the outline shows the set's edge).
REACHABLE_ALPHA, EXPECTED_ALPHA = 0.3, 0.25
#: Text size (px) of captions and legends.
FONT_PX = 16


def font(size: int = FONT_PX):
    """Pillow's bundled scalable font at ``size`` px (readable, with proper spacing)."""
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def shield_counter(info: dict) -> str:
    """The on-screen counter of a step's ``info["shield"]`` ("" without a shield)."""
    shield = info.get("shield")
    if not shield:
        return "no shield"
    n, k = int(shield.get("interventions", 0)), int(shield.get("stops", 0))
    return f"shield: {n} intervention{'s' * (n != 1)}, {k} stop{'s' * (k != 1)}"


def caption(image: np.ndarray, lines: list[str], right: str = "", alert: bool = False):
    """``image`` (H, W, 3) uint8 with ``lines`` at the top left and ``right`` at the top right
    on white boxes; with ``alert`` an orange frame (the shield replaced the proposal)."""
    from PIL import Image, ImageDraw

    pil = Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8))
    draw = ImageDraw.Draw(pil)
    f = font()
    y = 6
    for line in lines:
        box = draw.textbbox((8, y), line, font=f)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
        draw.text((8, y), line, fill=(0, 0, 0), font=f)
        y = box[3] + 6
    if right:
        w = draw.textlength(right, font=f)
        x = pil.width - w - 10
        box = draw.textbbox((x, 6), right, font=f)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
        draw.text((x, 6), right, fill=REACHABLE_RGB if alert else (0, 0, 0), font=f)
    if alert:
        draw.rectangle((0, 0, pil.width - 1, pil.height - 1), outline=REACHABLE_RGB, width=5)
    return pil


Hook = Callable[[Step], Any]


def smallest_part_capsules(occupancy: HumanOccupancy, m: Measurement, ta: float, tb: float):
    """Per body part, the smallest capsule over ``[ta, tb]`` among the part's human models:
    a ``Capsule`` of batch ``(P,)`` (it contains every point the robot must avoid)."""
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
        The policy; an [`HSMMMPCPolicy`][policies.hsmm_mpc.HSMMMPCPolicy] with via-points shows the
        expected occupancy it plans around.
    then : callable, optional
        Another per-step hook called first; its return value (end the episode) is returned.
    camera : Camera, optional
        Default ``VIDEO_CAMERA``.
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
        from PIL import ImageDraw

        base = step.env.unwrapped
        cam = self.camera
        img = base.render_frame(cam).astype(float)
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
        shield = step.info.get("shield", {})
        counter = shield_counter(step.info)
        alert = bool(shield.get("intervened"))
        pil = caption(
            img, [f"{self.title}   t = {base.time:5.2f} s".strip()],
            right=counter + ("  (fail-safe)" if alert else ""), alert=alert,
        )  # fmt: skip
        draw = ImageDraw.Draw(pil)
        draw.line([tuple(p) for p in self._ref_px.tolist()], fill=REFERENCE_RGB, width=2)
        if len(self._ee) > 1:
            ee_px = cam.project(np.asarray(self._ee))[0]
            draw.line([tuple(p) for p in ee_px.tolist()], fill=PATH_RGB, width=3)
        f = font(FONT_PX - 2)
        y = cam.height - 8
        for rgb, label in reversed(
            (
                (REACHABLE_RGB, "reachable (shield, next step)" if m is not None else ""),
                (EXPECTED_RGB, expected_label),
                (REFERENCE_RGB, "reference"),
                (PATH_RGB, "end effector"),
            )
        ):
            if label:
                y -= FONT_PX + 2
                box = draw.textbbox((26, y), label, font=f)
                draw.rectangle((6, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
                draw.rectangle((10, y + 3, 20, y + 13), fill=rgb)
                draw.text((26, y), label, fill=(0, 0, 0), font=f)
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
    else an ``EpisodeVideo`` writing ``path`` around it, closed on exit."""
    if path is None:
        yield then
        return
    video = EpisodeVideo(path, env, policy=policy, then=then, **kwargs)
    try:
        yield video
    finally:
        video.close()


__all__ = [
    "VIDEO_CAMERA",
    "EpisodeVideo",
    "caption",
    "episode_video",
    "paint",
    "shield_counter",
    "smallest_part_capsules",
]

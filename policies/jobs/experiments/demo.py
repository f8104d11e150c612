"""``safeshield demo``: one episode of the env with the scripted tracking controller; writes a
rendered frame (floor, pedestal, letter, robot, human, with the time and the shield's
intervention and stop counter written on it), a 3-D plot of EE path, reference and human arm,
and a JSON summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from policies.jobs.experiments import plots
from policies.jobs.experiments.video import caption, episode_video, shield_counter
from policies.scripted import TrackingController
from safeshield_env.envs.layout import OBS
from safeshield_env.envs.make import make_env, shield_options
from safeshield_env.jsonio import write_json
from safeshield_env.rollout import Step, run_episodes

#: The demo's video in its output folder.
VIDEO_NAME = "episode.mp4"
#: Every this many steps the human arm is drawn into ``paths.png`` (every third of them).
ARM_EVERY = 20


def shield_preset(shield: Any) -> str | None:
    """The shield preset ``shield`` (as [`make_env`][safeshield_env.envs.make.make_env] takes it)
    asks for: its name or YAML path, ``"default"`` for the wrapper's default, ``"custom"`` for a
    config object or mapping of overrides, None for no shield."""
    options = shield_options(shield)
    if options is None:
        return None
    config = options.get("config", "default")
    return str(config) if isinstance(config, str | Path) else "custom"


def run_demo(
    out: str | Path = "results/demo",
    seed: int = 0,
    video: bool = False,
    shield: bool | str | None = None,
    **env_kwargs: Any,
) -> dict:
    """Run the demo episode and write ``frame.png``, ``paths.png``, ``summary.json`` to ``out``
    (with ``video`` also ``episode.mp4``: ``policies.jobs.experiments.video``); ``shield`` as
    [`make_env`][safeshield_env.envs.make.make_env] takes it (a preset name, True, or None/False:
    none).

    The frame is rendered when half the reference time has passed (at the end if the episode
    ends earlier). Returns the summary dict (steps, return, success, contacts while moving,
    tracking errors, the shield preset, interventions and stops: None, 0 and 0 without a
    shield).
    """
    out = Path(out)
    env = make_env(shield, render_mode="rgb_array", **env_kwargs)
    base = env.unwrapped
    ee: list[np.ndarray] = []
    arms: list[np.ndarray] = []
    errs: list[float] = []
    frame: np.ndarray | None = None
    last: Step | None = None

    def snapshot(step: Step) -> np.ndarray:
        """The rendered scene with the letter, time and the shield's counter written on it."""
        text = [
            f"demo: letter {base.cfg.task.letter}, scripted tracking controller",
            f"t = {base.time:.2f} s",
        ]
        return np.asarray(caption(env.render(), text, right=shield_counter(step.info)))

    def record(step: Step) -> None:
        nonlocal frame, last
        last = step
        ee.append(step.obs[OBS["ee_pos"]].copy())
        if step.t == 0:
            return
        errs.append(step.info["tracking_error"])
        if step.t % ARM_EVERY == 0 and base.measurement is not None:
            arms.append(step.obs[OBS["human_pos"]].reshape(3, 3).copy())
        if frame is None and base.time >= 0.5 * base.ref_duration:
            frame = snapshot(step)

    try:
        policy = TrackingController(base.cfg.robot.a_max)
        clip = out / VIDEO_NAME if video else None
        with episode_video(clip, env, policy, record, title=f"demo {base.cfg.task.letter}") as hook:
            (stats,) = run_episodes(env, policy, seed=seed, on_step=hook)
        if frame is None and last is not None:
            frame = snapshot(last)
    finally:
        env.close()
    plots.save_image(frame, out / "frame.png")
    fig = plots.path_figure(
        {"reference": base.ref[:, :3], "EE": np.asarray(ee)},
        arms[::3],
        title=f"letter {base.cfg.task.letter}, human {base.cfg.human.motion}",
    )
    plots.save(fig, out / "paths.png")
    summary = {
        "letter": base.cfg.task.letter,
        "human_motion": base.cfg.human.motion,
        "steps": stats.steps,
        "return": stats.return_,
        "success": stats.success,
        "contacts_while_moving": stats.contacts_while_moving,
        "tracking_error_mean_m": float(np.mean(errs)),
        "tracking_error_max_m": float(np.max(errs)),
        "shield": shield_preset(shield),
        "interventions": stats.interventions,
        "stops": stats.stops,
    }
    write_json(out / "summary.json", summary, indent=2)
    return summary

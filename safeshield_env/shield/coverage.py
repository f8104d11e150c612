"""What the shield leaves unprotected: robot links or body parts it does not model, and parts
it models thinner than the simulated body.

The contact monitor's body ([`safeshield_env.human.body`][]) is posed from the current
keypoints, so a part lies inside the shield's model of it exactly when the part's inflation is
at least the simulated part's ``radius + extend`` (
[`reach`][safeshield_env.human.body.PartSpec.reach]).
[`coverage_gaps`][safeshield_env.shield.coverage.coverage_gaps] lists every way a config falls short
for a motion's keypoints; [`check_coverage`][safeshield_env.shield.coverage.check_coverage] warns
once per shield ([`UnprotectedWarning`][safeshield_env.shield.coverage.UnprotectedWarning]), or
refuses under ``strict``.
"""

from __future__ import annotations

import warnings

from safeshield_env.contracts import MotionSource
from safeshield_env.errors import ConfigError
from safeshield_env.human.body import simulated_parts
from safeshield_env.shield.config import ShieldConfig


class UnprotectedWarning(UserWarning):
    """The shield leaves robot links or body parts unmodelled, or models a part thinner than the
    simulated body: contacts there are not excluded by the guarantee."""


def coverage_gaps(config: ShieldConfig, names: tuple[str, ...] | None) -> list[str]:
    """Why ``config`` does not protect everything of a human with keypoints ``names``.

    Parameters
    ----------
    config : ShieldConfig
        The shield.
    names : tuple of str or None
        The motion's keypoints (None: no human, nothing to protect).

    Returns
    -------
    list of str
        One sentence per gap (empty: the robot's links and every simulated part are modelled,
        each at least as thick as the simulated body).
    """
    if names is None:
        return []
    gaps = []
    if config.robot_reach == "ee":
        gaps.append(
            "robot_reach: ee models only a ball around the end effector: contacts by the other "
            "links are not excluded (robot_reach: links protects the whole arm)"
        )
    modelled = {p.name: p for p in config.parts}
    sim = simulated_parts(names)
    left = [s.name for s in sim if s.name not in modelled]
    if left:
        gaps.append(
            f"model: {config.model} leaves the simulated parts {left} unmodelled: contacts "
            "with them are not excluded (model: body protects every part)"
        )
    for spec in sim:
        part = modelled.get(spec.name)
        if part is None:
            continue
        inflation = getattr(config.inflation, part.inflation)
        if inflation < spec.reach:
            extra = f" + hand {spec.extend} m" if spec.extend else ""
            gaps.append(
                f"inflation.{part.inflation} ({inflation} m) is below the simulated "
                f"{spec.name}'s radius {spec.radius} m{extra} = {spec.reach:.3g} m: the body "
                "pokes out of the model"
            )
    return gaps


def part_margins(config: ShieldConfig, names: tuple[str, ...]) -> dict[str, float]:
    """Per simulated part that ``config`` models: its inflation minus the simulated part's
    ``radius + extend`` (m; negative: the body pokes out of the model by that much)."""
    modelled = {p.name: p for p in config.parts}
    return {
        spec.name: getattr(config.inflation, modelled[spec.name].inflation) - spec.reach
        for spec in simulated_parts(names)
        if spec.name in modelled
    }


def describe_coverage(config: ShieldConfig, names: tuple[str, ...], label: str) -> str:
    """One paragraph for ``safeshield motion-stats``: the margin of every modelled part, and
    every gap of [`coverage_gaps`][safeshield_env.shield.coverage.coverage_gaps]."""
    margins = ", ".join(f"{k} {v:+.3g}" for k, v in part_margins(config, names).items())
    lines = [
        f"{label}: margin of the model over the simulated body (inflation - radius - hand), m: "
        f"{margins or 'no part modelled'}"
    ]
    lines += [f"- not protected: {g}" for g in coverage_gaps(config, names)]
    return "\n".join(lines)


def check_coverage(config: ShieldConfig, motion: MotionSource | None) -> list[str]:
    """Warn ([`UnprotectedWarning`][safeshield_env.shield.coverage.UnprotectedWarning], one warning
    naming every gap) or, with ``config.strict``, raise
    [`ConfigError`][safeshield_env.errors.ConfigError] when
    [`coverage_gaps`][safeshield_env.shield.coverage.coverage_gaps] finds any."""
    gaps = coverage_gaps(config, None if motion is None else tuple(motion.names))
    if gaps:
        msg = "the shield does not protect everything: " + "; ".join(gaps)
        if config.strict:
            raise ConfigError(f"shield.strict: {msg}")
        warnings.warn(msg, UnprotectedWarning, stacklevel=3)
    return gaps

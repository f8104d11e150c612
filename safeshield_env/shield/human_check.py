"""Is the human inside the shield's model? The guarantee holds only while every keypoint the
shield protects stays within the bounds its human models assume (docs: Concepts, "The assumptions").

A recorded motion is measured as the env plays it back (``safeshield_env.human.stats``) and
compared with [`ShieldConfig.bounds`][safeshield_env.shield.ShieldConfig.bounds]; a reactive human
(an adversary) cannot be measured ahead and is not checked here (the adversaries of
[`safeshield_env.testing`][] and the reaching co-worker of ``safeshield_env.human.reaching`` keep
their bounds by construction).
"""

from __future__ import annotations

import dataclasses
import warnings

from safeshield_env.contracts import MotionSource
from safeshield_env.errors import ConfigError
from safeshield_env.human.motion import HumanMotion, person_prefix, split_person
from safeshield_env.human.reaching import ReachingMotion
from safeshield_env.human.scene import Scene
from safeshield_env.human.stats import Exceedance, check_bounds, motion_stats
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.coverage import check_coverage


class HumanOutsideModelWarning(UserWarning):
    """The env's human exceeds a bound of the shield's human model: no guarantee where it does."""


def exceedances(config: ShieldConfig, motion: MotionSource | None) -> list[Exceedance]:
    """The bounds the (recorded) ``motion`` exceeds on the keypoints ``config`` protects; for a
    [`Scene`][safeshield_env.human.scene.Scene], every recorded person's (named with its
    prefix)."""
    if isinstance(motion, Scene):
        found = []
        for i, person in enumerate(motion.people):
            prefix = person_prefix(i)
            for e in exceedances(config, person):
                found.append(dataclasses.replace(e, keypoint=prefix + e.keypoint))
        return found
    if isinstance(motion, ReachingMotion):
        motion = motion.body  # the recording; its reaches keep the bounds by construction
    if not isinstance(motion, HumanMotion):
        return []
    used = {split_person(j)[1] for part in config.parts for j in part.joints}
    check = check_bounds(motion_stats(motion), config.bounds(), "shield")
    return [e for e in check.exceedances if e.keypoint in used]


def describe(found: list[Exceedance], source: str) -> str:
    """One message naming every exceeded bound."""
    parts = [
        f"{e.keypoint} {e.quantity} {e.max:.3g} > {e.bound:.3g} ({100 * e.time_fraction:.1f}% "
        "of the time)"
        for e in found
    ]
    return (
        f"human {source!r} exceeds the shield's model ({'; '.join(parts)}): the guarantee does "
        "not hold while it does (`safeshield motion-stats SPEC --shield CONFIG` shows the table)"
    )


def check_human(config: ShieldConfig, motion: MotionSource | None) -> list[Exceedance]:
    """Warn (``HumanOutsideModelWarning``) or, with ``config.strict``, raise
    [`ConfigError`][safeshield_env.errors.ConfigError] when ``motion`` exceeds ``config``'s bounds;
    and the same ([`UnprotectedWarning`][safeshield_env.shield.coverage.UnprotectedWarning]) when
    ``config`` leaves robot links or simulated body parts unmodelled, or inflates a part less than
    the simulated body's radius (+ hand)
    ([`check_coverage`][safeshield_env.shield.coverage.check_coverage]).

    Bone lengths are not checked: the simulated body is posed from the current keypoints, so
    a bone that changes length stays inside the model (``safeshield motion-stats`` reports
    the variation as information)."""
    check_coverage(config, motion)
    found = exceedances(config, motion)
    if found:
        msg = describe(found, getattr(motion, "source", "?"))
        if config.strict:
            raise ConfigError(f"shield.strict: {msg}")
        warnings.warn(msg, HumanOutsideModelWarning, stacklevel=3)
    return found

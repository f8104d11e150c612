"""The safety shield: formal verification of short-term plans (paper Sec. II, III-B).

``Shield`` is the shield loop as a plain object (no Gymnasium, no simulator): it owns the
fail-safe and decides what to execute; [`Verifier`][safeshield_env.shield.Verifier] verifies one
plan; [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper] adapts the shield to Gymnasium.
"""

from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.shield import Decision, PlanState, Shield
from safeshield_env.shield.verifier import REASONS, PlanCheck, Verdict, Verifier
from safeshield_env.shield.wrapper import ShieldWrapper, shield_of

__all__ = [
    "REASONS",
    "Decision",
    "PlanState",
    "Shield",
    "PlanCheck",
    "ShieldConfig",
    "ShieldWrapper",
    "Verdict",
    "Verifier",
    "shield_of",
]

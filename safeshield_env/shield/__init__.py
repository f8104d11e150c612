"""The safety shield: formal verification of short-term plans (paper Sec. II, III-B).

:class:`Verifier` is the plain-Python core (no Gymnasium); :class:`ShieldWrapper` is the
Gymnasium wrapper that executes only verified inputs.
"""

from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.verifier import REASONS, PlanCheck, Verdict, Verifier
from safeshield_env.shield.wrapper import ShieldWrapper, shield_of

__all__ = [
    "REASONS",
    "PlanCheck",
    "ShieldConfig",
    "ShieldWrapper",
    "Verdict",
    "Verifier",
    "shield_of",
]

"""The drawing task: letter demonstrations (S, M, C) and the tracking reference."""

from safeshield_env.task.letters import (
    DT,
    LETTERS,
    PAPER_COUNTS,
    PBDLIB_FILE,
    Demos,
    LetterTaskConfig,
    check_letter,
    generate_demos,
    load_pbdlib_letters,
    reference,
)

__all__ = [
    "DT",
    "LETTERS",
    "PAPER_COUNTS",
    "PBDLIB_FILE",
    "Demos",
    "LetterTaskConfig",
    "check_letter",
    "generate_demos",
    "load_pbdlib_letters",
    "reference",
]

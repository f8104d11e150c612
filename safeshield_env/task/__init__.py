"""The drawing task: letter demonstrations (generated S, M, C, or any letter from a file) and
the tracking reference."""

from safeshield_env.task.letters import (
    DT,
    FILE_DT,
    LETTER_NAME,
    LETTERS,
    PAPER_COUNTS,
    Demos,
    LetterTaskConfig,
    check_letter,
    file_letters,
    generate_demos,
    load_demo_file,
    make_demos,
    reference,
)

__all__ = [
    "DT",
    "FILE_DT",
    "LETTER_NAME",
    "LETTERS",
    "PAPER_COUNTS",
    "Demos",
    "LetterTaskConfig",
    "check_letter",
    "file_letters",
    "generate_demos",
    "load_demo_file",
    "make_demos",
    "reference",
]

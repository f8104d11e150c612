"""The tasks (the env is robot + human + task; [`Task`][safeshield_env.task.Task] is the contract):
[`DrawLetter`][safeshield_env.task.DrawLetter] (letter demonstrations, generated S, M, C or any
letter from a file, and the tracking reference) and [`Reach`][safeshield_env.task.Reach]
(goal-conditioned)."""

from safeshield_env.task.base import Task, TaskStep
from safeshield_env.task.draw_letter import DrawLetter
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
from safeshield_env.task.reach import Reach, ReachConfig

__all__ = [
    "DrawLetter",
    "Reach",
    "ReachConfig",
    "Task",
    "TaskStep",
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

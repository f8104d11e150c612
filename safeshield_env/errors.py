"""Exceptions that name the input at fault (file, field or value)."""

from __future__ import annotations


class SafeShieldError(ValueError):
    """Base class: every error raised on bad user input derives from it (and from ValueError)."""


class ConfigError(SafeShieldError):
    """An invalid configuration value, unknown key or wrong type; the message names the field."""


class MotionFileError(SafeShieldError):
    """A human-motion source that is missing or malformed; the message names the file or spec."""


class DemoDataError(SafeShieldError):
    """A letter/demonstration source that is missing or malformed."""

"""The force_control error hierarchy: every error this package raises is a ForceControlError."""

from __future__ import annotations


class ForceControlError(Exception):
    """Base of every error raised by force_control (bad parameters, bad inputs, bad bags)."""


class ParamsError(ForceControlError, ValueError):
    """A parameter value or a params file was rejected; the message names key, value, range."""

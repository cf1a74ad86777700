"""The sim_stage error hierarchy: every error this package raises is a StageError."""

from __future__ import annotations


class StageError(Exception):
    """Base of every error raised by sim_stage (bad parameters, bad inputs)."""


class ParamsError(StageError, ValueError):
    """A parameter value or a params file was rejected; the message names key, value, range."""

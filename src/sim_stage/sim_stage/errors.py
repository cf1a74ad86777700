"""The sim_stage error hierarchy: every error this package raises is a StageError (or one of
force_control's, whose tables and parameter machinery it uses)."""

from __future__ import annotations

from force_control.errors import ForceControlError


class StageError(ForceControlError):
    """Base of every error raised by sim_stage itself (bad stage inputs, experiments)."""

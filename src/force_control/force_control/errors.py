"""The force_control error hierarchy: every error this package raises is a ForceControlError."""

from __future__ import annotations


class ForceControlError(Exception):
    """Base of every error raised by force_control (bad parameters, bad inputs, bad bags)."""

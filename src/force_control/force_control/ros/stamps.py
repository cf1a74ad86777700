"""Timestamps: integer nanoseconds inside, builtin_interfaces/Time only at the edges."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def to_time(stamp_ns: int) -> Time:
    """A stamp (ns since the epoch of its clock) as a builtin_interfaces/Time."""
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def ns_of(stamp: Time) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)

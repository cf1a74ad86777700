"""What the controller core hands its node (pure): a sample's answer, notices, the status.

The node publishes an :class:`Answer`, logs each :class:`Notice` (throttling the ``ignored``
ones per kind) and turns a :class:`Status` into /diagnostics; the core itself never logs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt


class Answer(NamedTuple):  # one per sample: a tuple, not a frozen dataclass
    """What one sample is answered with: the arm's command, and the state row if it was controlled.

    ``command``: in the command interface's unit (force_control.core.command): m/s for a
    velocity or a twist, m for a position; for the joint interfaces the speed along the force
    axis, and ``joints`` the command of every joint (rad or rad/s, in the chain's order).
    """

    command: float
    state: tuple[float, ...] | None
    joints: npt.NDArray[np.float64] | None = None


@dataclass(frozen=True)
class Notice:
    """Something the node should tell: ``level`` info, warn, ignored (throttled per ``kind``) or stop."""

    level: str
    text: str
    kind: str = ''


@dataclass(frozen=True)
class Status:
    """The core's health for /diagnostics: ``level`` ok, warn or error."""

    level: str
    message: str
    values: dict[str, object]

"""What every force_control command-line tool shares: its usage error and its main loop.

Errors of the packages become one line on stderr and exit status 2; Ctrl-C exits 130;
nothing reaches the user as a traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from force_control.errors import ForceControlError


class UsageError(ForceControlError, ValueError):
    """A command-line value is invalid."""


def format_value(value: object) -> str:
    """A metric for a table: 4 significant digits, '-' for none."""
    if value is None:
        return '-'
    if isinstance(value, float):
        return f'{value:.4g}' if math.isfinite(value) else str(value)
    return str(value)


def run_cli(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen sub-command's ``run(args) -> status``."""
    args = parser.parse_args(argv)
    try:
        status: int = args.run(args)
    except ForceControlError as exc:
        print(f'{parser.prog}: error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:  # a path the system refuses (too long, no permission, a full disk, ...)
        reason = f'{exc.filename}: {exc.strerror}' if exc.filename is not None and exc.strerror else str(exc)
        print(f'{parser.prog}: error: {reason}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{parser.prog}: interrupted', file=sys.stderr)
        return 130
    return status

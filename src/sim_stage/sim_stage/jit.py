"""The one place that compiles the numeric kernels with numba.

The plant, sensor and control-law kernels are written once, as plain scalar Python over
float64 arrays, and compiled with ``numba.njit``: the single-step classes call them one step
at a time, the offline simulator calls the very same compiled functions inside a loop over
scenarios and steps. Set ``NUMBA_DISABLE_JIT=1`` to run them as plain Python (debugging,
coverage). The compiled code is cached next to the sources.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numba

F = TypeVar('F', bound=Callable[..., object])


def kernel(func: F) -> F:
    """Compile ``func`` in nopython mode with IEEE semantics (no fastmath), cached on disk."""
    compiled: F = numba.njit(cache=True, fastmath=False, error_model='numpy')(func)
    return compiled

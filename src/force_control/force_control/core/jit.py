"""The one place that compiles the numeric kernels with numba.

The plant, sensor and control-law kernels are written once, as plain scalar Python over
float64 arrays, and compiled with ``numba.njit``: the single-step classes call them one step
at a time, the offline simulator calls the very same compiled functions inside a loop over
scenarios and steps. Set ``NUMBA_DISABLE_JIT=1`` to run them as plain Python (debugging,
coverage).

Compiled code is cached on disk. numba invalidates a cached function only when its own
source file changes, not when a kernel it calls from another file does, so the cache lives in
a directory named after a hash of every source file of the packages that hold kernels: any
edit starts a fresh cache instead of reusing stale machine code. Those packages are this one
and every installed package that registers itself under the entry-point group
``force_control.kernels`` (the simulator's kernels call the laws'), so this module names none
of the packages that depend on it.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar, cast

KERNEL_GROUP = 'force_control.kernels'


def kernel_packages() -> list[str]:
    """This package and those registered in the ``force_control.kernels`` entry-point group."""
    registered = {entry.value for entry in importlib.metadata.entry_points(group=KERNEL_GROUP)}
    return sorted({__name__.split('.')[0], *registered})


def _source_digest() -> str:
    digest = hashlib.sha256()
    for name in kernel_packages():
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):  # registered, but not importable here
            continue
        if spec is None or not spec.submodule_search_locations:
            continue
        for root in spec.submodule_search_locations:
            for path in sorted(Path(root).rglob('*.py')):
                digest.update(path.name.encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> str:
    digest = _source_digest()
    chosen = os.environ.get('NUMBA_CACHE_DIR', '')
    if os.path.basename(chosen) == digest:  # already keyed (inherited from a parent process)
        return chosen
    base = chosen or os.path.join(
        os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache'),
        'force_control',
        'numba',
    )
    return os.path.join(base, digest)


os.environ['NUMBA_CACHE_DIR'] = _cache_dir()

import numba  # noqa: E402  (must see NUMBA_CACHE_DIR)
from numba.core import config as _numba_config  # noqa: E402

_numba_config.reload_config()  # type: ignore[no-untyped-call, unused-ignore]

F = TypeVar('F', bound=Callable[..., object])


def kernel(func: F) -> F:
    """Compile ``func`` in nopython mode with IEEE semantics (no fastmath), cached on disk."""
    return cast(F, numba.njit(cache=True, fastmath=False, error_model='numpy')(func))

"""The one place that compiles the numeric kernels with numba.

The plant, sensor and control-law kernels are written once, as plain scalar Python over
float64 arrays, and compiled with ``numba.njit``: the single-step classes call them one step
at a time, the offline simulator calls the very same compiled functions inside a loop over
scenarios and steps. Set ``NUMBA_DISABLE_JIT=1`` to run them as plain Python (debugging,
coverage).

Compiled code is cached on disk. numba invalidates a cached function only when its own
source file changes, not when a kernel it calls from another file does; so the project's
kernels - and only they: numba's settings for anything else in the process are left alone -
get a cache locator of their own (:class:`KernelCacheLocator`), whose source stamp is a hash
of every kernel source file (the files that define kernels and the project modules they
import), made once, when the first kernel is compiled: any edit of one of them recompiles.
Finding those files parses every module of the packages (a third of a second, in every process
that starts); so the hash is kept beside the cache under a key of the modules' sizes and
modification times, as Python keeps its bytecode, and found again while no module changed.
The packages with kernels are this one and every installed package that registers itself
under the entry-point group ``force_control.kernels`` (the simulator's kernels call the
laws'), so this module names none of the packages that depend on it. The cache is
``$NUMBA_CACHE_DIR`` if set, else ``~/.cache/force_control/numba``.

The locator subclasses numba's (``numba.core.caching``, not public API; numba is pinned in
requirements.txt and src/force_control/test/test_jit.py holds it to what this relies on).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import importlib.util
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
from numba.core import caching

KERNEL_GROUP = 'force_control.kernels'


@functools.cache
def kernel_packages() -> tuple[str, ...]:
    """This package and those registered in the ``force_control.kernels`` entry-point group."""
    registered = {entry.value for entry in importlib.metadata.entry_points(group=KERNEL_GROUP)}
    return tuple(sorted({__name__.split('.')[0], *registered}))


def _package_files() -> dict[str, Path]:
    """Every module of the kernel packages, by dotted name."""
    files: dict[str, Path] = {}
    for name in kernel_packages():
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):  # registered, but not importable here
            continue
        if spec is None or not spec.submodule_search_locations:
            continue
        for root in spec.submodule_search_locations:
            for path in sorted(Path(root).rglob('*.py')):
                parts = path.relative_to(root).with_suffix('').parts
                files['.'.join((name, *parts)).removesuffix('.__init__')] = path
    return files


def kernel_sources(files: dict[str, Path] | None = None) -> list[Path]:
    """The files that define kernels (they use this module) and the project modules they
    import, transitively: what a kernel's machine code can depend on (of ``files``, the kernel
    packages' modules by name; None: found now)."""
    files = _package_files() if files is None else files
    trees = {name: ast.parse(path.read_text(encoding='utf-8')) for name, path in files.items()}
    todo = [
        name
        for name, tree in trees.items()
        if any(_is_kernel(d) for node in tree.body if isinstance(node, ast.FunctionDef) for d in node.decorator_list)
    ]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo += [m for m in _imported(trees[name]) if m in trees and m not in seen]
    return sorted(files[name] for name in seen)


def _is_kernel(decorator: ast.expr) -> bool:
    return isinstance(decorator, ast.Name) and decorator.id == 'kernel'


def _imported(tree: ast.Module) -> set[str]:
    """The modules ``tree`` imports by absolute name: ``import a.b``, ``from a.b import c`` (a.b,
    and a.b.c in case c is a module), with their parent packages."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names |= {node.module, *(f'{node.module}.{alias.name}' for alias in node.names)}
    return names | {parent for name in names for parent in _parents(name)}


def _parents(name: str) -> list[str]:
    parts = name.split('.')
    return ['.'.join(parts[:i]) for i in range(1, len(parts))]


@functools.cache
def kernel_digest() -> str:
    """A hash of every kernel source (:func:`kernel_sources`): the kernels' cache stamp; the
    one kept in the cache (``kernel_digest`` there) while the packages' modules are unchanged."""
    files = _package_files()
    key = hashlib.sha256()
    for name, path in sorted(files.items()):
        stat = path.stat()
        key.update(f'{name} {stat.st_size} {stat.st_mtime_ns}\n'.encode())
    memo = Path(cache_base()) / 'kernel_digest'
    try:
        known_key, known = memo.read_text(encoding='ascii').split()
    except (OSError, ValueError, UnicodeDecodeError):  # none kept yet, or not one of ours
        known_key, known = '', ''
    if known_key == key.hexdigest():
        return known
    digest = hashlib.sha256()
    for path in kernel_sources(files):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    stamp = digest.hexdigest()[:16]
    try:  # whole or not at all: processes starting together may write it at once
        memo.parent.mkdir(parents=True, exist_ok=True)
        partial = memo.with_name(f'{memo.name}.{os.getpid()}')
        partial.write_text(f'{key.hexdigest()} {stamp}\n', encoding='ascii')
        os.replace(partial, memo)
    except OSError:  # a read-only cache: found again next time
        pass
    return stamp


def cache_base() -> str:
    """Where the kernels are cached: $NUMBA_CACHE_DIR if set, else the user's cache."""
    return os.environ.get('NUMBA_CACHE_DIR') or os.path.join(
        os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache'), 'force_control', 'numba'
    )


class KernelCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba's cache locator for the project's kernels only: stamped with :func:`kernel_digest`,
    so that an edit of any kernel source, not only the function's own file, recompiles."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        subpath = self.get_suitable_cache_subpath(py_file)  # type: ignore[no-untyped-call, unused-ignore]
        self._cache_path = os.path.join(cache_base(), subpath)

    def get_cache_path(self) -> str:
        return self._cache_path

    def get_source_stamp(self) -> str:
        return kernel_digest()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> KernelCacheLocator | None:
        if str(getattr(py_func, '__module__', '')).split('.')[0] not in kernel_packages():
            return None  # not ours: numba's own locators, as configured
        locator: KernelCacheLocator | None = super().from_function(py_func, py_file)  # type: ignore[no-untyped-call, unused-ignore]
        return locator


if KernelCacheLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, KernelCacheLocator)

F = TypeVar('F', bound=Callable[..., object])


def kernel(func: F) -> F:
    """Compile ``func`` in nopython mode with IEEE semantics (no fastmath), cached on disk."""
    return cast(F, numba.njit(cache=True, fastmath=False, error_model='numpy')(func))

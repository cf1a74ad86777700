"""The kernels' compile cache is the project's own: its kernels get force_control.core.jit's
locator, stamped with a hash of every kernel source, and nothing else in the process is touched
(NUMBA_CACHE_DIR, other numba functions). Also pins the numba internals the locator relies on."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from force_control.core import jit


def test_the_kernel_sources_are_the_files_that_define_kernels_and_what_they_import() -> None:
    names = {p.relative_to(p.parents[1]).as_posix() for p in jit.kernel_sources()}
    assert {'core/laws.py', 'core/safety.py', 'core/reference.py', 'core/command.py'} <= names
    assert 'ros/loop.py' not in names and 'nodes/controller_node.py' not in names, 'no node code in the stamp'


def test_kernels_get_the_projects_locator_and_other_numba_functions_numbas_own(tmp_path: Path) -> None:
    foreign = tmp_path / 'foreign_module.py'
    foreign.write_text('import numba\n\n@numba.njit(cache=True)\ndef plus_one(x):\n    return x + 1\n')
    code = textwrap.dedent("""
        import os, sys
        import force_control.core.jit as jit
        assert 'NUMBA_CACHE_DIR' not in os.environ, 'the whole process was given a cache directory'
        from force_control.core.safety import is_stale
        assert is_stale(0, 10, 5)
        locator = is_stale._cache._impl._locator
        assert type(locator) is jit.KernelCacheLocator and locator.get_source_stamp() == jit.kernel_digest()
        assert locator.get_cache_path().startswith(jit.cache_base())
        sys.path.insert(0, sys.argv[1])
        import foreign_module
        assert foreign_module.plus_one(1) == 2
        assert type(foreign_module.plus_one._cache._impl._locator) is not jit.KernelCacheLocator
        print('ok')
    """)
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['XDG_CACHE_HOME'] = str(tmp_path / 'cache')
    run = subprocess.run(
        [sys.executable, '-c', code, str(tmp_path)], capture_output=True, text=True, timeout=300, env=env, check=False
    )
    assert run.returncode == 0 and run.stdout.strip() == 'ok', run.stderr
    assert list((tmp_path / 'cache' / 'force_control' / 'numba').iterdir()), 'the kernel was cached there'


def test_an_edit_of_an_imported_kernel_source_changes_the_stamp(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    before = jit.kernel_digest()
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path))  # no stamp kept there yet
    sources = jit.kernel_sources()
    copies = {p: p.read_bytes() for p in sources}
    edited = next(p for p in sources if p.name == 'safety.py')
    monkeypatch.setattr(Path, 'read_bytes', lambda self: copies[self] + (b'#' if self == edited else b''))
    jit.kernel_digest.cache_clear()
    try:
        assert jit.kernel_digest() != before
    finally:
        monkeypatch.undo()
        jit.kernel_digest.cache_clear()
    assert jit.kernel_digest() == before


def test_the_stamp_is_kept_while_no_module_changes_and_made_again_when_one_does(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path))
    jit.kernel_digest.cache_clear()
    stamp = jit.kernel_digest()
    assert (tmp_path / 'kernel_digest').read_text().split()[1] == stamp
    edited = next(p for p in jit.kernel_sources() if p.name == 'safety.py')
    copies = {p: p.read_bytes() for p in jit.kernel_sources()}
    monkeypatch.setattr(Path, 'read_bytes', lambda self: copies[self] + (b'#' if self == edited else b''))
    jit.kernel_digest.cache_clear()
    assert jit.kernel_digest() == stamp, 'the same sizes and times: the kept stamp, the sources not read'
    times = edited.stat()
    os.utime(edited, ns=(times.st_atime_ns, times.st_mtime_ns + 1_000_000_000))  # as an edit leaves it
    try:
        jit.kernel_digest.cache_clear()
        assert jit.kernel_digest() != stamp, 'a module changed: the sources read and hashed again'
    finally:
        os.utime(edited, ns=(times.st_atime_ns, times.st_mtime_ns))
        monkeypatch.undo()
        jit.kernel_digest.cache_clear()
    assert jit.kernel_digest() == stamp

"""ruff is clean everywhere; mypy --strict is clean on every module without ROS imports."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import REPO

BIN = Path(sys.prefix) / 'bin'


def modules(ros: bool) -> list[str]:
    """The modules of both packages that import rclpy (ros=True) or do not (the pure core)."""
    names = []
    for package in ('sim_stage', 'force_control'):
        for path in sorted((REPO / 'src' / package / package).glob('*.py')):
            uses_ros = 'rclpy' in path.read_text(encoding='utf-8')
            if uses_ros == ros and path.stem != '__init__':
                names.append(f'{package}.{path.stem}')
    return names


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(args), cwd=REPO, capture_output=True, text=True, timeout=600, check=False)


def test_ruff_is_clean() -> None:
    result = run(str(BIN / 'ruff'), 'check', 'src', 'test', 'bench')
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_strict_clean_on_the_pure_core() -> None:
    pure = [arg for name in modules(ros=False) for arg in ('-m', name)]
    assert len(pure) >= 2 * 14
    strict = run(str(BIN / 'mypy'), '--strict', '--no-error-summary', *pure)
    assert strict.returncode == 0, strict.stdout + strict.stderr


def test_mypy_is_strict_clean_on_the_nodes_but_for_rclpys_own_untyped_parts() -> None:
    nodes = [arg for name in modules(ros=True) for arg in ('-m', name)]
    assert len(nodes) >= 2 * 5
    result = run(str(BIN / 'mypy'), '--strict', '--allow-untyped-calls', '--implicit-reexport',
                 '--no-error-summary', *nodes)
    assert result.returncode == 0, result.stdout + result.stderr

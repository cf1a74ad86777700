"""ruff is clean everywhere; mypy --strict is clean on every module without ROS imports."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import REPO

BIN = Path(sys.prefix) / 'bin'


def pure_modules() -> list[str]:
    """Every module of both packages that imports no ROS client library."""
    names = []
    for package in ('sim_stage', 'force_control'):
        for path in sorted((REPO / 'src' / package / package).glob('*.py')):
            if 'rclpy' not in path.read_text(encoding='utf-8') and path.stem != '__init__':
                names.append(f'{package}.{path.stem}')
    return names


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(args), cwd=REPO, capture_output=True, text=True, timeout=600, check=False)


def test_ruff_is_clean() -> None:
    result = run(str(BIN / 'ruff'), 'check', 'src', 'test', 'bench')
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_strict_clean_on_the_pure_core() -> None:
    modules = [arg for name in pure_modules() for arg in ('-m', name)]
    assert len(modules) >= 2 * 14
    strict = run(str(BIN / 'mypy'), '--strict', '--no-error-summary', *modules)
    assert strict.returncode == 0, strict.stdout + strict.stderr

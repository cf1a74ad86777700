"""ruff is clean everywhere; mypy --strict is clean on every module without ROS imports."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import REPO

BIN = Path(sys.prefix) / 'bin'
# rclpy or a ROS message/service package, imported at the start of a line
ROS_IMPORT = (
    r'^\s*(?:import|from) (?:rclpy|std_msgs|geometry_msgs|sensor_msgs|diagnostic_msgs|rosgraph_msgs|'
    r'builtin_interfaces|rcl_interfaces|std_srvs|force_control_msgs)\b'
)


def modules(ros: bool) -> list[str]:
    """The modules of the three packages that use rclpy, directly or through another (ros=True), or not."""
    imports: dict[str, set[str]] = {}
    direct: set[str] = set()
    for package in ('sim_stage', 'force_control', 'force_control_bags'):
        root = REPO / 'src' / package
        for path in sorted((root / package).rglob('*.py')):
            if path.stem == '__init__':
                continue
            name = '.'.join(path.relative_to(root).with_suffix('').parts)
            text = path.read_text(encoding='utf-8')
            found = re.findall(r'^\s*from ((?:sim_stage|force_control)[\w.]*) import ([\w, ()]+)', text, re.M)
            # `from pkg.sub import module` imports that module: count both spellings
            imports[name] = {m for m, _ in found} | {
                f'{m}.{n.split(" as ")[0].strip(" ()")}' for m, names in found for n in names.split(',')
            }
            if re.search(ROS_IMPORT, text, re.M):
                direct.add(name)
    uses = set(direct)
    while True:
        grown = uses | {name for name, deps in imports.items() if deps & uses}
        if grown == uses:
            break
        uses = grown
    return sorted(name for name in imports if (name in uses) == ros)


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(args), cwd=REPO, capture_output=True, text=True, timeout=600, check=False)


def test_ruff_is_clean() -> None:
    result = run(str(BIN / 'ruff'), 'check', 'conftest.py', 'src', 'test', 'bench')
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_leaves_every_file_as_it_is() -> None:
    result = run(str(BIN / 'ruff'), 'format', '--check', 'conftest.py', 'src', 'test', 'bench')
    assert result.returncode == 0, result.stdout + result.stderr


# The three mypy runs, started together (a module fixture): each is one CPU-bound process of
# about 17 s, and the suite's runner has two cores.
MYPY_RUNS = {
    'as configured': ['--no-error-summary'],
    'pure core': ['--strict', '--no-error-summary'],
    'nodes': ['--strict', '--allow-untyped-calls', '--implicit-reexport', '--no-error-summary'],
}


@pytest.fixture(scope='module')
def mypy() -> Iterator[dict[str, subprocess.CompletedProcess[str]]]:
    pure = [arg for name in modules(ros=False) for arg in ('-m', name)]
    nodes = [arg for name in modules(ros=True) for arg in ('-m', name)]
    assert len(pure) >= 2 * 14 and len(nodes) >= 2 * 5
    targets = {'as configured': [], 'pure core': pure, 'nodes': nodes}
    started = {}
    try:
        for name, flags in MYPY_RUNS.items():
            # Each its own cache: runs with other flags would invalidate each other's.
            cache = ['--cache-dir', str(REPO / '.mypy_cache' / name.replace(' ', '_'))]
            started[name] = subprocess.Popen(
                [str(BIN / 'mypy'), *flags, *cache, *targets[name]],
                cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
        results = {}
        for name, process in started.items():
            out, err = process.communicate(timeout=600)
            results[name] = subprocess.CompletedProcess(process.args, process.returncode, out, err)
        yield results
    finally:
        for process in started.values():
            if process.poll() is None:
                process.kill()
                process.wait()


def test_mypy_runs_as_configured_at_the_repository_root(
    mypy: dict[str, subprocess.CompletedProcess[str]],
) -> None:
    result = mypy['as configured']
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_strict_clean_on_the_pure_core(mypy: dict[str, subprocess.CompletedProcess[str]]) -> None:
    strict = mypy['pure core']
    assert strict.returncode == 0, strict.stdout + strict.stderr


def test_mypy_is_strict_clean_on_the_nodes_but_for_rclpys_own_untyped_parts(
    mypy: dict[str, subprocess.CompletedProcess[str]],
) -> None:
    result = mypy['nodes']
    assert result.returncode == 0, result.stdout + result.stderr

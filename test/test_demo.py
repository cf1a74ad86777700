"""`make demo` on a fresh clone: venv from the pinned requirements, the graph, a bag and its plot."""

from __future__ import annotations

import subprocess
import tarfile
from pathlib import Path

from test_experiment_ros import leftover_processes

from conftest import REPO
from force_control.bags.analysis import STATE_TOPIC, analyse
from force_control.bags.reader import open_bag


def fresh_clone(target: Path) -> Path:
    """What a clone of this tree would hold: tracked files plus new ones not ignored (no venv, no bags)."""
    listed = (
        subprocess.run(
            ['git', 'ls-files', '-co', '--exclude-standard', '-z'], cwd=REPO, capture_output=True, check=True
        )
        .stdout.decode()
        .split('\0')
    )
    archive = target.parent / 'tree.tar'
    with tarfile.open(archive, 'w') as tar:
        for name in filter(None, listed):
            if (REPO / name).exists() or (REPO / name).is_symlink():
                tar.add(REPO / name, arcname=name, recursive=False)
    with tarfile.open(archive) as tar:
        tar.extractall(target, filter='tar')
    return target


def test_make_demo_on_a_fresh_clone_records_analyses_and_plots(tmp_path: Path) -> None:
    clone = fresh_clone(tmp_path / 'clone')
    assert not (clone / '.venv').exists()
    # The conftest's private domain and localhost-only discovery are inherited through make.
    result = subprocess.run(['make', 'demo'], cwd=clone, capture_output=True, text=True, timeout=900, check=False)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert not leftover_processes(clone), 'make demo stops every process it started'
    bags = [p for p in (clone / 'bags').iterdir() if (p / 'metadata.yaml').is_file()]
    assert len(bags) == 1
    bag = open_bag(bags[0])
    assert bag.topics[STATE_TOPIC].count > 5000, 'about 15 s of the 1 kHz loop'
    # Whether the real-time loop met its deadlines depends on the machine's load: not asserted here.
    assert analyse(bag)['controller'] == 'ttca'
    plot = bags[0].with_suffix('.png')
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'bag:  bags/{bags[0].name}' in result.stdout and f'plot: bags/{plot.name}' in result.stdout
    assert 'peak_error_pct' in result.stdout

"""`make demo` on a fresh clone: the Makefile's install into its venv, the graph, a bag and its plot.

The clone's venv is new, but sees this one's site-packages (a .pth line), so `make` installs the
pinned requirements from what is there and the clone's own packages in editable mode, in
seconds instead of minutes. Building the venv from nothing is what every CI run of
`make test` does on its fresh clone.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import tarfile
from pathlib import Path

from test_experiment_ros import leftover_processes

from conftest import REPO
from force_control_bags.analysis import analyse
from force_control_bags.reader import open_bag
from force_control_bags.run import STATE_TOPIC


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
    subprocess.run([sys.executable, '-m', 'venv', str(clone / '.venv')], check=True, timeout=300)
    site = sysconfig.get_path('purelib')
    (clone / '.venv' / Path(site).relative_to(sys.prefix) / 'seed.pth').write_text(site + '\n', encoding='utf-8')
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
    imported = subprocess.run(
        [str(clone / '.venv' / 'bin' / 'python'), '-c', 'import force_control, sim_stage; print(force_control.__file__, sim_stage.__file__)'],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout  # fmt: skip
    assert imported.count(str(clone / 'src')) == 2, 'the clone ran its own packages'
    ours = subprocess.run(
        [sys.executable, '-c', 'import force_control; print(force_control.__file__)'],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout  # fmt: skip
    assert str(REPO / 'src') in ours, 'and left this venv as it was'

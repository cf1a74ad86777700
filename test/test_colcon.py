"""`colcon build` of ros2_ws works and installs what `ros2 run` would execute."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import REPO

COLCON = Path(sys.prefix) / 'bin' / 'colcon'


def test_colcon_build_installs_the_packages_and_their_executables(tmp_path: Path) -> None:
    build = subprocess.run(
        [str(COLCON), '--log-base', str(tmp_path / 'log'), 'build', '--build-base',
         str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=REPO / 'ros2_ws', capture_output=True, text=True, timeout=300, check=False,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    assert 'Finished <<< sim_stage' in build.stdout
    assert 'Finished <<< force_control' in build.stdout
    install = tmp_path / 'install'
    for package in ('sim_stage', 'force_control'):
        share = install / package / 'share'
        assert (share / 'ament_index' / 'resource_index' / 'packages' / package).is_file()
        assert (share / package / 'package.xml').is_file()
    assert (install / 'sim_stage' / 'share' / 'sim_stage' / 'config' / 'jhu_stage.yaml').is_file()
    assert (install / 'force_control' / 'share' / 'force_control' / 'config' / 'sine_test.yaml').is_file()
    executable = install / 'force_control' / 'lib' / 'force_control' / 'force_experiment'
    assert os.access(executable, os.X_OK)

    # What `ros2 run force_control force_experiment` does after sourcing the workspace.
    script = (f'. "{install}/setup.sh" && "{executable}" sweep --controllers ttc --frequencies 1 '
              f'--duration 4 --json && python -c "import force_control; print(force_control.__file__)"')
    env = {**os.environ, 'PATH': f'{sys.prefix}/bin:{os.environ["PATH"]}'}
    run = subprocess.run(['sh', '-c', script], capture_output=True, text=True, timeout=300,
                         check=False, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    out = run.stdout.strip().splitlines()
    assert out[-1].startswith(str(install)), 'the installed copy, not the source tree, must run'
    rows = json.loads('\n'.join(out[:-1]))['rows']
    assert rows[0]['controller'] == 'ttc'

"""Each command interface end to end: the controller driving a velocity, a position and a twist
servo through the real processes, in lockstep sample for sample what the offline simulator
computes (the arm's commands in the bag, the bags analysed by force_bag), and in real time."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from std_msgs.msg import Float64MultiArray

from conftest import CONFIG, REPO
from force_control import layouts
from force_control.config import DEFAULTS
from force_control.protocol import COMMAND_TOPICS
from force_control.ros.wire_read import decode_float64_array, decode_stamped_vectors
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.reader import open_bag
from force_control_bags.run import FIELD, load_run
from rosgraph import Processes, graph
from sim_stage.experiments.spec import load_experiment
from sim_stage.offline import simulate

BIN = Path(sys.prefix) / 'bin'
INTERFACES = ('velocity', 'position', 'twist')
DURATION_S = 4.0  # two periods of the 0.5 Hz sine: one after the transient for the error metric


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, capture_output=True, text=True, timeout=900, cwd=REPO, check=False)


@pytest.fixture(scope='module')
def interfaces(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, Path]]:
    """config/experiments/command_interfaces.yaml for TTCA alone, shortened, through the graph."""
    directory = tmp_path_factory.mktemp('interfaces')
    document = yaml.safe_load((REPO / 'config' / 'experiments' / 'command_interfaces.yaml').read_text())
    document['duration_s'] = DURATION_S
    document['sweep'][0]['values'] = ['ttca']
    # The twist servo's axis is -z of its frame, and the controller sends its twist along it
    # (both only matter to the twist case): the linear z it sends is minus the speed.
    document['sim_stage'] = {'twist.axis': [0.0, 0.0, -1.0]}
    document['outer_force_controller'] = {'twist.axis': [0.0, 0.0, -1.0]}
    experiment = directory / 'interfaces.yaml'
    experiment.write_text(yaml.safe_dump(document))
    out = directory / 'bags'
    result = run(
        str(BIN / 'force_experiment'), 'run', str(experiment), '--backend', 'ros', '--out', str(out), '--jobs', '2'
    )
    assert result.returncode == 0, result.stderr
    yield experiment, out / 'interfaces'


def commands(bag_dir: Path, interface: str) -> np.ndarray:
    """What the controller sent the servo, per message: m/s, m, or the twist's linear z (m/s)."""
    topic = '/' + COMMAND_TOPICS[interface]
    buffer = read_topic_buffers(open_bag(bag_dir), [topic])[topic]
    payloads = [buffer.buffer[a:b].tobytes() for a, b in zip(buffer.starts, buffer.ends, strict=True)]
    if interface == 'twist':
        return np.array([decode_stamped_vectors(layouts.TWIST_STAMPED, p).linear[2] for p in payloads])
    return np.array([decode_float64_array(p).values[0] for p in payloads])


@pytest.mark.parametrize('interface', INTERFACES)
def test_each_interface_in_lockstep_is_the_offline_trajectory_to_1e_9(
    interfaces: tuple[Path, Path], interface: str
) -> None:
    experiment_file, bags = interfaces
    experiment = load_experiment(str(experiment_file))
    case = next(c for c in experiment.cases() if c.coords['via'] == interface)
    stage, controller = experiment.configs(case)
    offline = simulate([stage.scenario(controller, experiment.duration_s)])
    steps = offline.time_s.size
    state = load_run(open_bag(bags / case.name)).state
    assert state.shape[0] >= steps
    state = state[:steps]
    assert np.round(state[:, FIELD['stamp_s']] * 1000).astype(int).tolist() == list(range(steps))
    for field, ours in (('f_n', offline.measured_n[0]), ('xd_dot_m_per_s', offline.command_m_per_s[0])):
        assert np.max(np.abs(state[:, FIELD[field]] - ours)) <= 1e-9, field
    assert np.max(np.abs(state[:, FIELD['gamma_hat_m_per_n']] - offline.gamma_hat[0])) <= 1e-9
    sent = commands(bags / case.name, interface)[:steps]
    # The twist's frame axis is -z: its linear z is minus the speed along the axis.
    expected = -offline.arm_command[0] if interface == 'twist' else offline.arm_command[0]
    assert np.max(np.abs(sent - expected)) <= 1e-9
    if interface == 'position':
        # The position reference moves by the law's velocity times a period (never lead-limited here).
        assert np.allclose(np.diff(sent), offline.command_m_per_s[0][1:] * 1e-3, rtol=0.0, atol=1e-12)


def test_the_twist_and_velocity_interfaces_drive_the_same_axis_and_the_position_servo_another(
    interfaces: tuple[Path, Path],
) -> None:
    _, bags = interfaces
    states = {i: load_run(open_bag(bags / f'ttca_via_{i}')).state[: round(DURATION_S * 1000)] for i in INTERFACES}
    assert np.array_equal(states['velocity'], states['twist'])
    assert not np.array_equal(states['velocity'][:, FIELD['f_n']], states['position'][:, FIELD['f_n']])


def test_force_bag_analyses_the_bag_of_each_interface(interfaces: tuple[Path, Path]) -> None:
    _, bags = interfaces
    result = run(str(BIN / 'force_bag'), 'analyse', *(str(bags / f'ttca_via_{i}') for i in INTERFACES), '--json')
    assert result.returncode == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [row['command_interface'] for row in rows] == list(INTERFACES)
    for row in rows:
        assert row['samples'] >= DURATION_S * 1000 and row['controller'] == 'ttca'
        assert row['peak_error_pct'] is not None and np.isfinite(row['peak_error_pct'])


@pytest.mark.parametrize('interface', INTERFACES)
def test_each_interface_runs_in_real_time(procs: Processes, interface: str) -> None:
    """Stage and controller in real time at 1 kHz: the loop closes through the interface's topic,
    the stage pairs each command with its sample (its latency figures), nothing latches.

    sensor_timeout_ms is 500: this is about the interface, and a shared, loaded machine stalls
    a process for 20 ms often and for 200 ms now and then (doc/reliability.md).
    """
    files = ('--params-file', str(CONFIG / 'jhu_stage.yaml'), '--params-file', str(CONFIG / 'sine_test.yaml'))
    procs.start('sim_stage', *files, '-p', f'servo_interface:={interface}', name='stage')
    procs.start(
        'outer_force_controller',
        *files,
        *('-p', f'command_interface:={interface}', '-p', 'sensor_timeout_ms:=500.0'),
        name='controller',
    )
    with graph() as g:
        states = g.collect_states('outer_force_controller/state')
        commands = g.collect(TwistStamped if interface == 'twist' else Float64MultiArray, COMMAND_TOPICS[interface])
        diagnostics = g.collect(DiagnosticArray, '/diagnostics')
        assert g.spin_until(lambda: len(states) >= 2000, 120.0), procs.log('controller')

        def stage_latency() -> list[float]:
            return [
                float(kv.value)
                for d in diagnostics
                for s in d.status
                if s.name == 'sim_stage: loop'
                for kv in s.values
                if kv.key == 'latency_p50_ms'
            ]

        assert g.spin_until(lambda: any(math.isfinite(v) for v in stage_latency()), 10.0), 'no command paired'
    rows = np.array(states)
    stopped = [line for line in procs.log('controller').splitlines() if 'safe stop' in line]
    assert np.all(rows[:, FIELD['stop']] == 0) and not stopped, stopped
    # The contact is held: the force stays above the law's contact threshold on nearly every
    # sample. Not a band around the reference: f_d itself swings 0.1 ... 0.5 N, and a stall of a
    # loaded machine holds the servo's last command for a moment and adds its own error (a band
    # of 0.3 +- 0.25 N failed there twice in one day, 0.262 and 0.276 at the 99th percentile).
    in_contact = rows[1000:, FIELD['f_n']] > DEFAULTS.law.contact_threshold_n
    assert np.mean(in_contact) > 0.99, 'the loop holds the contact'
    assert commands, 'commands on the interface topic'
    for name in ('stage', 'controller'):
        assert 'Traceback' not in procs.log(name) and 'ignored' not in procs.log(name), procs.log(name)

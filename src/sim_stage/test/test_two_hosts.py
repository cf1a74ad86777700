"""Two hosts: the stage on one, the controller and the recorder on another, over a real link.

The test makes two network namespaces joined by a veth pair (nothing else is reachable from
either: each has its own ``lo`` and one end of the pair), runs ``sim_stage`` in one and
``outer_force_controller`` + ``bag_recorder`` in the other as real processes, with DDS
discovery restricted to those two hosts (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` plus
``ROS_STATIC_PEERS=<the other side>``) on the run's private domain. It proves that a lockstep
run of exactly SAMPLES samples closes the loop across the link - every state message answers
its sample, every command echoes it, and the trajectory is the offline simulator's to 1e-9 -
that the bag holds every message of every sample from sample 0, that the graph held exactly
the three nodes (and the pacing helper), and, from the veth's byte counters, that at least the
bytes of all those samples crossed the link: Fast DDS's shared-memory transport did not carry
them, though both namespaces share /dev/shm (its locators name a host id hashed from the
host's IPv4 addresses, which differ, so each side takes the other's for a remote host).

The nodes start only once both ends of the veth pair carry traffic. The kernel reports the
second end running up to a second after ``ip link set up``, and Fast DDS lists a host's
interfaces once, when a participant is made, leaving out those not running: a node started
before that announces only 127.0.0.1, and the other host sends all its discovery there - its own
loopback - so the endpoints never match. A race with a node's start-up (about a second), lost in
about half the runs when other DDS processes started at the same time; a packet capture of a
failing run showed the controller's host announcing 127.0.0.1 only. Real hosts are no different:
start the nodes once the network is up. A node started before warns that its peers will never
reach it (force_control.ros.network), which the second test shows.

A small helper (this file run as a script, inside the controller's namespace) releases the
paused stage once the recorder has matched every publisher, and holds the stage at most
RECORDER_WINDOW samples ahead of what the recorder has written, by sim_stage.graph.supervisor's rule.
Skipped where network namespaces or veth pairs cannot be made (not root, no netns support).
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from force_control.config import load_controller
from force_control.protocol import sample_echo
from force_control.ros.arm_io import SAFE_STOP_LABEL
from force_control_bags import decode as cdr
from force_control_bags.analysis import analyse
from force_control_bags.reader import open_bag, read_topics
from force_control_bags.run import FIELD, STATE_TOPIC
from rosgraph import BIN, Processes, graph, processes, write_params
from sim_stage.graph.pacing import RECORDER_WINDOW, next_hold_s, paced_topics
from sim_stage.offline import simulate
from sim_stage.stage_config import load_stage

# Not conftest.CONFIG: the helper runs this file as a script, and importing conftest there
# would replace the domain the test gave it with one of its own.
CONFIG = Path(__file__).resolve().parents[1] / 'config'  # the package's (a link to the repository's)
FILES = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
SAMPLES = 3000  # 3 s of simulated time at 1 kHz
DT_S = 0.001  # the stage's rate, 1 kHz
WRENCH = '/force_torque_sensor_broadcaster/wrench'
COMMANDS = '/velocity_controller/commands'
FROM_STAGE = (WRENCH, '/joint_states', '/clock')  # what crosses the link towards the controller's host
NODES = {'sim_stage', 'outer_force_controller', 'bag_recorder', 'probe'}
RUN_TOPICS = paced_topics('velocity')  # the topics with one message per sample of this graph
STAGE_ADDRESS, CONTROLLER_ADDRESS = '10.213.0.1', '10.213.0.2'  # a /30 inside the test's namespaces only
# Environment that would point discovery elsewhere than the two hosts.
FOREIGN_DDS_SETTINGS = (
    'ROS_DISCOVERY_SERVER',
    'ROS_SUPER_CLIENT',
    'FASTRTPS_DEFAULT_PROFILES_FILE',
    'FASTDDS_DEFAULT_PROFILES_FILE',
    'RMW_IMPLEMENTATION',
)
_names = itertools.count()
UNREACHABLE = 'peers will never reach it'  # the warning of force_control.ros.network


@dataclass(frozen=True)
class Host:
    """One network namespace with one end of the veth pair."""

    namespace: str
    veth: str
    address: str
    peer: str  # the other host's address

    def link(self, attribute: str) -> str:
        """``attribute`` of this host's end of the veth pair, from its /sys/class/net entry."""
        return ip('netns', 'exec', self.namespace, 'cat', f'/sys/class/net/{self.veth}/{attribute}').stdout.strip()

    def veth_bytes(self) -> tuple[int, int]:
        """(received, sent) bytes of this host's end of the veth pair so far."""
        return int(self.link('statistics/rx_bytes')), int(self.link('statistics/tx_bytes'))

    def env(self) -> dict[str, str]:
        """The environment of a process on this host: discovery of this host and the peer only."""
        env = {k: v for k, v in os.environ.items() if k not in FOREIGN_DDS_SETTINGS}
        env.update(
            ROS_DOMAIN_ID=os.environ['ROS_DOMAIN_ID'],
            ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
            ROS_STATIC_PEERS=self.peer,
        )
        return env


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30, check=False)
    if check and result.returncode != 0:
        msg = f'ip {" ".join(args)}: {result.stderr.strip()}'
        raise RuntimeError(msg)
    return result


def delete_namespace(namespace: str) -> None:
    """Kill what is left in ``namespace`` (only this test's processes run there), then delete it."""
    listed = ip('netns', 'pids', namespace, check=False)
    for pid in (int(p) for p in listed.stdout.split()):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    ip('netns', 'del', namespace, check=False)


@pytest.fixture
def hosts() -> Iterator[tuple[Host, Host]]:
    """The stage's host and the controller's host, joined by a veth pair; deleted afterwards."""
    if os.geteuid() != 0:
        pytest.skip('network namespaces need root')
    if shutil.which('ip') is None:
        pytest.skip('no `ip` (iproute2) to make network namespaces with')
    tag = f'{os.getpid()}{"abcdefghijklmnopqrstuvwxyz"[next(_names) % 26]}'
    stage = Host(f'fc2h{tag}s', f'v{tag}s', STAGE_ADDRESS, CONTROLLER_ADDRESS)
    controller = Host(f'fc2h{tag}c', f'v{tag}c', CONTROLLER_ADDRESS, STAGE_ADDRESS)
    made: list[str] = []
    try:
        for host in (stage, controller):
            result = ip('netns', 'add', host.namespace, check=False)
            if result.returncode != 0:
                pytest.skip(f'cannot make a network namespace: {result.stderr.strip()}')
            made.append(host.namespace)
        # Both ends are made inside the namespaces: nothing appears in the caller's.
        result = ip(
            'link',
            'add',
            stage.veth,
            'netns',
            stage.namespace,
            'type',
            'veth',
            'peer',
            'name',
            controller.veth,
            'netns',
            controller.namespace,
            check=False,
        )
        if result.returncode != 0:
            pytest.skip(f'cannot make a veth pair: {result.stderr.strip()}')
        for host in (stage, controller):
            ip('-n', host.namespace, 'addr', 'add', f'{host.address}/30', 'dev', host.veth)
            ip('-n', host.namespace, 'link', 'set', 'lo', 'up')
            ip('-n', host.namespace, 'link', 'set', host.veth, 'up')
        wait_for_links((stage, controller))
        yield stage, controller
    finally:
        for namespace in made:
            delete_namespace(namespace)


def wait_for_links(hosts: Sequence[Host], running: bool = True, timeout_s: float = 10.0) -> None:
    """Wait until the veth is running at both ends (or at neither): a participant made before it
    runs sees only ``lo``."""
    deadline = time.monotonic() + timeout_s
    while any((h.link('operstate') == 'up') != running for h in hosts):
        if time.monotonic() > deadline:
            states = {h.veth: h.link('operstate') for h in hosts}
            pytest.fail(f'the veth pair is not {"running" if running else "down"} after {timeout_s:g} s: {states}')
        time.sleep(0.05)


def start_on(procs: Processes, host: Host, argv: Sequence[str], name: str) -> subprocess.Popen[bytes]:
    """``argv`` on ``host``, stopped by ``procs`` (by pid) at the end; `ip netns exec` execs it,
    so the pid is the node's own."""
    return procs.spawn(['ip', 'netns', 'exec', host.namespace, *argv], name, host.env())


def node(executable: str, *files: Path) -> list[str]:
    return [str(BIN / executable), '--ros-args', *(a for f in (*FILES, *files) for a in ('--params-file', str(f)))]


def test_a_lockstep_run_across_a_network_link_closes_the_loop_and_is_recorded_whole(
    hosts: tuple[Host, Host], tmp_path: Path
) -> None:
    stage_host, controller_host = hosts
    params = write_params(
        tmp_path / 'two_hosts.yaml',
        {
            'sim_stage': {
                'mode': 'lockstep',
                'wait_for_controller_s': 60.0,
                'initial_force_n': 0.3,
                'paused': True,
                'hold_at_s': min(SAMPLES, RECORDER_WINDOW) * DT_S,
            },
            'outer_force_controller': {'controller': 'ttca', 'reference.frequency_hz': 1.0, 'use_sim_time': True},
            'bag_recorder': {'output_dir': str(tmp_path / 'bags'), 'bag_name': 'two_hosts'},
        },
    )
    received_before, sent_before = controller_host.veth_bytes()
    with processes(tmp_path) as procs:
        nodes = {
            'recorder': start_on(procs, controller_host, node('bag_recorder', params), 'recorder'),
            'controller': start_on(procs, controller_host, node('outer_force_controller', params), 'controller'),
            'stage': start_on(procs, stage_host, node('sim_stage', params), 'stage'),
        }
        helper = start_on(procs, controller_host, [sys.executable, __file__, 'pace', str(SAMPLES)], 'helper')
        deadline = time.monotonic() + 180.0
        while helper.poll() is None:
            died = {name: p.returncode for name, p in nodes.items() if p.poll() is not None}
            assert not died, f'{died} exited early: ' + ''.join(procs.log(n) for n in died)
            assert time.monotonic() < deadline, 'the helper never finished: ' + procs.log('helper')
            time.sleep(0.2)
        assert helper.returncode == 0, procs.log('helper')
        for name in ('stage', 'controller', 'recorder'):  # the sources first: the recorder has it all
            assert procs.stop(nodes[name]) == 0, procs.log(name)
        assert all(p.poll() is not None for p in procs.started)
    received, sent = (a - b for a, b in zip(controller_host.veth_bytes(), (received_before, sent_before), strict=True))
    report = json.loads([line for line in procs.log('helper').splitlines() if line.startswith('{')][-1])
    assert set(report['nodes']) == NODES, 'the three nodes and the helper, and no one else'

    bag = open_bag(tmp_path / 'bags' / 'two_hosts')
    # One command more than samples: the controller's safe command as it exits.
    assert {t: bag.topics[t].count for t in RUN_TOPICS} == {**dict.fromkeys(RUN_TOPICS, SAMPLES), COMMANDS: SAMPLES + 1}
    data = read_topics(bag, RUN_TOPICS)
    stamps = [n * 1_000_000 for n in range(SAMPLES)]
    wrench = cdr.wrench_stamped(data[WRENCH].payloads)
    assert wrench['stamp_ns'].tolist() == stamps, 'every sample, from sample 0, in order'
    assert cdr.clock(data['/clock'].payloads).tolist() == stamps
    joints = cdr.joint_state(data['/joint_states'].payloads)
    assert joints['stamp_ns'].tolist() == stamps
    state = cdr.controller_state(data[STATE_TOPIC].payloads)
    assert np.round(state[:, FIELD['stamp_s']] * 1000).astype(int).tolist() == list(range(SAMPLES))
    *commands, exit_command = [deserialize_message(raw, Float64MultiArray) for raw in data[COMMANDS].payloads]
    assert (exit_command.layout.dim[0].label, list(exit_command.data)) == (SAFE_STOP_LABEL, [0.0])
    assert [c.layout.dim[0].label for c in commands] == [sample_echo(s) for s in stamps], 'command n answers sample n'
    assert np.array_equal([c.data[0] for c in commands], state[:, FIELD['xd_dot_m_per_s']])

    # The closed loop across the link is the one the offline simulator computes.
    stage = load_stage(FILES, overrides={'initial_force_n': 0.3})
    config = load_controller(FILES, overrides={'controller': 'ttca', 'reference.frequency_hz': 1.0})
    offline = simulate([stage.scenario(config, SAMPLES * stage.dt_s)])
    assert np.max(np.abs(wrench['force_z'] - offline.measured_n[0])) <= 1e-9
    assert np.max(np.abs(joints['position'][:, 0] - offline.position_m[0])) <= 1e-9
    assert np.max(np.abs(state[:, FIELD['xd_dot_m_per_s']] - offline.command_m_per_s[0])) <= 1e-9
    metrics = analyse(bag)
    assert metrics['controller'] == 'ttca' and metrics['samples'] == SAMPLES and not metrics['safety_stops']
    assert metrics['peak_error_pct'] is not None and metrics['peak_error_pct'] < 10.0, 'the force follows'

    # The samples went over the veth, not through shared memory: at least their bytes crossed.
    payload_bytes = sum(len(p) for t in FROM_STAGE for p in data[t].payloads)
    command_bytes = sum(len(p) for p in data[COMMANDS].payloads)
    figures = f'veth: {received} B in, {sent} B out; payloads: samples {payload_bytes} B, commands {command_bytes} B'
    assert received >= payload_bytes, figures
    assert sent >= command_bytes, figures
    for name in nodes:
        assert UNREACHABLE not in procs.log(name), 'the link ran when it started: nothing to warn of'


def test_a_node_started_before_its_link_runs_says_that_its_peers_will_never_reach_it(
    hosts: tuple[Host, Host], tmp_path: Path
) -> None:
    stage_host, controller_host = hosts
    ip('-n', controller_host.namespace, 'link', 'set', controller_host.veth, 'down')
    wait_for_links(hosts, running=False)
    with processes(tmp_path) as procs:
        stage = start_on(procs, stage_host, node('sim_stage'), 'stage')
        deadline = time.monotonic() + 60.0
        while UNREACHABLE not in procs.log('stage'):
            assert stage.poll() is None, procs.log('stage')
            assert time.monotonic() < deadline, 'no warning: ' + procs.log('stage')
            time.sleep(0.1)
        assert procs.stop(stage) == 0, procs.log('stage')
    [warning] = [line for line in procs.log('stage').splitlines() if UNREACHABLE in line]
    assert 'WARN' in warning and '[sim_stage]' in warning and CONTROLLER_ADDRESS in warning, warning


# -- the helper: runs inside the controller's namespace ------------------------------------------


def pace(samples: int, timeout_s: float = 120.0) -> int:
    """Release the paused stage once the recorder has matched every publisher, keep it at most
    RECORDER_WINDOW samples ahead of the recorder, and print what this host's graph held as JSON."""
    deadline = time.monotonic() + timeout_s
    with graph() as g:
        g.release_when_recorder_matched(RUN_TOPICS, timeout_s)
        hold_s = min(samples, RECORDER_WINDOW) * DT_S
        while (written := g.recorded_samples(RUN_TOPICS)) < samples:
            assert time.monotonic() < deadline, f'the recorder has {written} of {samples} samples'
            if (moved := next_hold_s(written, hold_s, samples * DT_S, DT_S)) is not None:
                assert all(r.successful for r in g.set_parameters('/sim_stage', {'hold_at_s': moved}))
                hold_s = moved
            g.spin_for(0.1)
        nodes = sorted(name for name, _ in g.probe.get_node_names_and_namespaces())
    print(json.dumps({'nodes': nodes}), flush=True)
    return 0


if __name__ == '__main__':
    if sys.argv[1:2] != ['pace'] or len(sys.argv) != 3:
        sys.exit(f'usage: {sys.argv[0]} pace SAMPLES (the helper of test_two_hosts.py)')
    sys.exit(pace(int(sys.argv[2])))

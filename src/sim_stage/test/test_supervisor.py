"""The supervisor: its pacing rule (the lockstep stage holds at most RECORDER_WINDOW samples ahead
of what the recorder has written) and its parameter clients. (Its processes are exercised in test_graph_processes and others.)"""

from __future__ import annotations

import contextlib
import math
import os
import select
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import IO

import pytest
from hypothesis import given
from hypothesis import strategies as st

from force_control_bags.reader import open_bag
from sim_stage.graph.pacing import RECORDER_WINDOW, next_hold_s
from sim_stage.graph.supervisor import Supervisor

DT_S = 0.001


@given(final=st.integers(1, 5000), advances=st.lists(st.integers(0, 400), min_size=1, max_size=60))
def test_the_hold_follows_the_recorder_by_a_window_in_quarter_steps_and_ends_at_the_final_hold(
    final: int, advances: list[int]
) -> None:
    hold_s = min(final, RECORDER_WINDOW) * DT_S  # where the supervisor releases the stage
    written = 0
    for advance in [*advances, final]:  # the recorder catches up with the stage, at the end all of it
        written = min(round(hold_s / DT_S), written + advance)  # it cannot pass the stage's hold
        moved = next_hold_s(written, hold_s, final * DT_S, DT_S)
        if moved is not None:
            assert moved <= min(final, written + RECORDER_WINDOW) * DT_S, 'never more than a window ahead'
            assert moved > hold_s, 'only forward'
            assert moved == final * DT_S or moved >= hold_s + RECORDER_WINDOW * DT_S / 4, 'not per poll'
            hold_s = moved
    for _ in range(math.ceil(final / RECORDER_WINDOW) * 4 + 1):  # the recorder keeps up from here on
        written = round(hold_s / DT_S)
        hold_s = next_hold_s(written, hold_s, final * DT_S, DT_S) or hold_s
    assert hold_s == final * DT_S, 'the run ends at its final hold exactly'
    assert next_hold_s(final, hold_s, final * DT_S, DT_S) is None, 'and stays there'


def test_without_a_final_hold_or_the_runs_topics_the_stage_runs_free() -> None:
    assert next_hold_s(0, RECORDER_WINDOW * DT_S, math.inf, DT_S) is None, 'nothing written yet: stays'
    assert next_hold_s(1000, 0.5, math.inf, DT_S) == (1000 + RECORDER_WINDOW) * DT_S
    assert next_hold_s(None, 0.5, math.inf, DT_S) == 0.0, 'hold_at_s 0: no hold'
    assert next_hold_s(None, 0.5, 2.0, DT_S) == 2.0, 'nothing to wait for: straight to the final hold'
    assert next_hold_s(None, 2.0, 2.0, DT_S) is None


def test_parameter_calls_reuse_one_client_per_node(tmp_path: Path) -> None:
    """A lockstep case sets the stage's hold window hundreds of times: no client per call."""
    with Supervisor('realtime', tmp_path / 'logs', record=False) as graph:
        graph.start()
        for _ in range(20):
            assert graph.probe.get_parameters('sim_stage', ['rate_hz']) == [1000.0]
            graph.set_parameters('outer_force_controller', {'k_f': 0.5})
        clients = graph.probe.node.clients
        assert len(list(clients)) <= 2 * 6, f'{len(list(clients))} clients after 40 calls'


def test_a_lockstep_release_waits_only_for_the_topics_the_recorder_records(tmp_path: Path) -> None:
    """The release waits until the nodes publishing the run's topics have proven their match
    with the recorder; a recorder told to record one topic is waited for on that one alone."""
    wrench = '/force_torque_sensor_broadcaster/wrench'
    overlay = {
        'bag_recorder': {'output_dir': str(tmp_path / 'bags'), 'bag_name': 'one', 'topics': wrench},
        'sim_stage': {'hold_at_s': 0.2},
    }
    with Supervisor('lockstep', tmp_path / 'logs', overlay=overlay) as graph:
        graph.start(timeout_s=60.0)
        status = graph.probe.recorder_status()
        assert list(status['matched_publishers']) == [wrench]
        assert status['proven_nodes'] == {wrench: 1}, 'the stage proved its match before the release'
        graph.wait_for_messages(wrench, 200, 60.0)
    assert open_bag(tmp_path / 'bags' / 'one').topics[wrench].count == 200, 'from sample 0'


def test_the_stage_ground_truth_is_recorded_by_default_and_the_controller_never_reads_it(tmp_path: Path) -> None:
    truth, state = '/sim_stage/ground_truth', '/outer_force_controller/state'
    overlay = {
        'bag_recorder': {'output_dir': str(tmp_path / 'bags'), 'bag_name': 'truth'},
        'sim_stage': {'hold_at_s': 0.3},
    }
    with Supervisor('lockstep', tmp_path / 'logs', overlay=overlay) as graph:
        graph.start(timeout_s=60.0)
        graph.wait_for_messages(state, 300, 60.0)
        readers = {i.node_name for i in graph.probe.node.get_subscriptions_info_by_topic(truth)}
        writers = {i.node_name for i in graph.probe.node.get_publishers_info_by_topic(truth)}
    assert readers == {'bag_recorder'} and writers == {'sim_stage'}
    bag = open_bag(tmp_path / 'bags' / 'truth')
    assert bag.topics[truth].type_name == 'force_control_msgs/msg/StageTruth'
    assert bag.topics[truth].count == bag.topics[state].count == 300, 'one per sample, from sample 0'


STUBBORN_GRAPH = textwrap.dedent("""
    import signal, subprocess, sys, time
    from sim_stage.graph.processes import stop_processes
    # Three 'nodes' in sessions of their own that ignore SIGINT, as a node busy in a C call does.
    code = 'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); print(flush=True); time.sleep(600)'
    nodes = [
        subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, start_new_session=True)
        for _ in range(3)
    ]
    for node in nodes:
        node.stdout.readline()  # SIGINT is ignored from here on
    try:  # the test presses Ctrl-C once it has read the pids: from the print on
        print(' '.join(str(n.pid) for n in nodes), flush=True)
        time.sleep(600)
    except KeyboardInterrupt:  # the first Ctrl-C: stop the graph, patiently
        print('stopping', flush=True)
        stop_processes(nodes, timeout_s=600.0)
""")


def test_a_second_ctrl_c_while_the_graph_stops_hurries_the_rest_instead_of_leaving_them_running() -> None:
    tool = subprocess.Popen(
        [sys.executable, '-c', STUBBORN_GRAPH], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    pids: list[int] = []
    try:
        assert tool.stdout is not None
        pids = [int(p) for p in line_within(tool.stdout, 60.0).split()]
        tool.send_signal(signal.SIGINT)
        assert line_within(tool.stdout, 60.0) == 'stopping\n'
        time.sleep(0.5)  # into the first node's patient wait
        tool.send_signal(signal.SIGINT)
        assert tool.wait(timeout=120) != 0, 'the second Ctrl-C still ends the tool'
        assert not [pid for pid in pids if alive(pid)], 'every node is stopped'
    finally:
        for pid in [tool.pid, *pids]:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
        tool.wait()


def line_within(pipe: IO[str], timeout_s: float) -> str:
    """The next line from ``pipe``, or '' if none comes within ``timeout_s`` (no hang)."""
    ready, _, _ = select.select([pipe], [], [], timeout_s)
    return pipe.readline() if ready else ''


def alive(pid: int) -> bool:
    """Whether ``pid`` is running (a zombie, exited but not reaped by its parent, is not)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


HELD_NODE = textwrap.dedent("""
    import signal, sys, time
    from force_control.ros.loop import init
    init('held', [])
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)  # as a node held in a C call answers neither

    def held_here():
        print('held', flush=True)
        time.sleep(600)

    held_here()
""")


def test_a_node_that_answers_no_signal_is_killed_with_its_stacks_in_its_log(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    from sim_stage.graph.processes import stop_process

    log_path = tmp_path / 'held.log'
    with open(log_path, 'wb') as log:
        node = subprocess.Popen(
            [sys.executable, '-c', HELD_NODE], stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        deadline = time.monotonic() + 120.0
        while 'held' not in log_path.read_text() and time.monotonic() < deadline and node.poll() is None:
            time.sleep(0.05)
        assert stop_process(node, timeout_s=0.5) == -signal.SIGKILL
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(node.pid, signal.SIGKILL)
        node.wait()
    assert 'in held_here' in log_path.read_text(), 'the stack it was held in is in its log'
    said = capfd.readouterr().err
    assert f'process {node.pid} did not exit 0.5 s after SIGINT: sending SIGTERM' in said
    assert f'process {node.pid} did not exit 5 s after SIGTERM: sending SIGKILL' in said

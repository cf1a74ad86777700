"""Real time degrades visibly, not silently: a stalled controller shows on /diagnostics and in
the bag, the stage brings the servo to rest, nothing runs away, and the loop comes back.

The stall is made, not hoped for: the controller's process is stopped (SIGSTOP) for 0.3 s,
six times the stage's command_timeout_ms and three times the controller's sensor_timeout_ms,
in a real-time graph of three processes recording everything. No wall-clock figure is
asserted: a slower machine only lengthens the stall. (bench/realtime_loop.py --load N shows
the same under CPU hogs, with numbers.)

Two outcomes are both the design: the controller takes the newest sample of its backlog and
goes on, or - when the stage itself was held up too (Fast DDS's shared-memory transport can
block a writer while a stopped reader holds its port's lock) - it finds the force stale and
latches the safe stop, zero velocity, until ~/reset.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import WrenchStamped

from conftest import CONFIG
from force_control import protocol
from force_control_bags import decode as cdr
from force_control_bags.analysis import analyse
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.reader import open_bag, read_topics
from force_control_bags.run import STATE_TOPIC, load_run
from rosgraph import graph, processes
from sim_stage.graph.spec import CONTROLLER, RECORDER
from sim_stage.graph.supervisor import Supervisor

STALL_S = 0.3
STALE = 1


def test_a_stalled_controller_shows_in_the_bag_the_servo_rests_and_the_loop_recovers(tmp_path: Path) -> None:
    with Supervisor(
        'realtime',
        tmp_path / 'logs',
        params_files=[CONFIG / 'sine_test.yaml'],
        overlay={
            RECORDER: {'output_dir': str(tmp_path), 'bag_name': 'stall'},
            # not 20 ms: this shared machine stalls a process that long now and then
            CONTROLLER: {'sensor_timeout_ms': 100.0},
        },
    ) as graph:
        graph.start()
        graph.spin_for(2.0)
        controller = next(s.process for s in graph.started if s.spec.name == CONTROLLER)
        os.kill(controller.pid, signal.SIGSTOP)
        try:
            time.sleep(STALL_S)
        finally:
            os.kill(controller.pid, signal.SIGCONT)
        graph.spin_for(1.0)
        reset, why = graph.trigger(f'/{CONTROLLER}/reset')
        assert reset, why
        reset_at_ns = time.time_ns()
        # 2.5 s of states after the reset, however long a loaded machine takes to record them.
        at_reset = graph.probe.recorded(STATE_TOPIC)
        graph.wait_for_messages(STATE_TOPIC, at_reset + 2500, timeout_s=120.0)
        codes = graph.stop()
    assert codes == [0, 0, 0]
    bag = open_bag(tmp_path / 'stall')
    loop = analyse(bag)['loop']
    # Visible: the stage counted the ticks whose command did not come; the controller, the
    # samples it skipped behind newer ones (each still safety-checked).
    assert loop['late_commands'] >= 0.05 / 0.001
    assert loop['controller_skipped_samples'] >= 1

    # The stall: the longest time without a state, by the controller's own write times (the
    # bag's publish times). Not by the recorder's receive times: a recorder running more than
    # the stall behind - once, in a loaded suite, 29 ms was its longest gap - takes its
    # backlog right through it.
    run = load_run(bag)
    published = np.array(read_topics(bag, [STATE_TOPIC])[STATE_TOPIC].publish_time_ns, dtype=np.int64)
    gap = int(np.argmax(np.diff(published)))
    assert (published[gap + 1] - published[gap]) / 1e9 >= 0.25
    # In the stage's time, the samples no state answered around it. Where the stage ran on
    # through the stall, the servo came to rest in them (command_timeout_ms), not where the last
    # command left it; where the stage was held up too (the second outcome above), it ticked
    # through them afterwards and the checks below on every command and force are what holds.
    answered = np.round(run.column('stamp_s') * 1e9).astype(np.int64)
    if (answered[gap + 1] - answered[gap]) / 1e9 >= 0.25:
        # The stage ran on: its servo's timeout fired (in the second outcome it did not tick
        # through the stall, and no timeout is due: seen once in a fresh clone's suite, 1535
        # commands late and none missing).
        assert loop['missing_commands'] >= 1
        joints = cdr.joint_state(read_topic_buffers(bag, ['/joint_states'])['/joint_states'])
        unanswered = (joints['stamp_ns'] > answered[gap]) & (joints['stamp_ns'] < answered[gap + 1])
        # At rest for at least a third of the stall, not merely at its end: the command the
        # controller published just before it was stopped can reach the stage only after SIGCONT
        # (seen once: logged 301 ms late) and move the servo in the stall's last samples.
        at_rest = np.abs(joints['velocity'][unanswered]) < 1e-3
        assert at_rest.sum() >= STALL_S / 3 / 0.001, 'the servo came to rest during the stall'

    # Nothing ran away: every command finite and within the clamp, the force far inside the
    # limit; a stop, if any, is the stale-force stop with zero velocity from then on.
    stop, command = run.column('stop'), run.column('xd_dot_m_per_s')
    assert set(np.unique(stop).tolist()) <= {0.0, STALE}
    assert np.all(np.isfinite(command)) and np.abs(command).max() <= 0.5
    assert np.all(command[stop == STALE] == 0.0)
    assert np.abs(run.column('f_n')).max() < 1.5

    # Back after ~/reset: running, and the force follows the reference again.
    after_reset = published > reset_at_ns + 1_000_000_000
    assert after_reset.sum() > 500
    assert np.all(stop[after_reset] == 0)
    # Not every sample: on a loaded machine (a fresh clone's suite once ran this with 93 % of
    # commands late and a 76 ms gap in the samples) a stall holds the servo's last command and
    # moves the force 0.1 N for a moment; the loop is back when nearly all of it is on the reference.
    assert np.percentile(np.abs(run.column('df_n')[after_reset]), 95) < 0.05


def test_a_stage_far_behind_real_time_still_stops_on_ctrl_c(tmp_path: Path) -> None:
    """Stopped (SIGSTOP) for 10 s, the real-time stage finds 10 000 ticks due at once. It
    catches up at most MAX_CATCH_UP_TICKS ticks a timer call, so a Ctrl-C in the middle of the
    catch-up ends it a few ticks later, not after the backlog: on a machine too loaded for the
    device to keep real time, one call once caught up for ever, deaf to Ctrl-C (sim_arm still
    ticking 30 s after SIGINT in a suite beside three benches). Counted in samples, not seconds."""
    backlog_ticks = 10_000  # at the stage's 1 kHz
    with processes(tmp_path) as procs, graph() as g:
        wrenches = g.collect(WrenchStamped, '/' + protocol.WRENCH_TOPIC)
        stage = procs.start('sim_stage', '--params-file', str(CONFIG / 'jhu_stage.yaml'), name='stage')
        assert g.spin_until(lambda: len(wrenches) > 100, 60.0), procs.log('stage')
        os.kill(stage.pid, signal.SIGSTOP)
        g.spin_for(backlog_ticks / 1000)
        stopped = len(wrenches)
        os.kill(stage.pid, signal.SIGCONT)
        assert g.spin_until(lambda: len(wrenches) > stopped, 60.0), 'the stage did not tick again'
        os.kill(stage.pid, signal.SIGINT)
        interrupted = len(wrenches)
        assert stage.wait(timeout=60.0) == 0, procs.log('stage')
        g.spin_for(0.5)
    after = len(wrenches) - interrupted
    assert after < backlog_ticks / 20, f'{after} samples published after the Ctrl-C: the backlog was caught up first'

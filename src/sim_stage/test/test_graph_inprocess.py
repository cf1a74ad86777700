"""The nodes in one process (private context, one executor): lockstep against the offline loop."""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from conftest import CONFIG
from force_control.config import load_controller
from force_control.nodes.controller_node import OuterForceController
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import load
from force_control.protocol import STATE_FIELDS
from rosgraph import graph
from sim_stage.offline import simulate
from sim_stage.params import STAGE_PARAMS
from sim_stage.stage_config import load_stage
from sim_stage.stage_node import StageNode

FILES = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
FIELD = {name: i for i, name in enumerate(STATE_FIELDS)}


def overrides(table: object, node: str, values: dict[str, object]) -> list[Parameter]:
    """The node's parameters as the params files set them, plus ``values``."""
    merged = {**load(table, node, FILES), **values}  # type: ignore[arg-type]
    return [Parameter(k, value=v) for k, v in merged.items() if not (isinstance(v, list) and not v)]


def test_lockstep_in_one_process_reproduces_the_offline_loop() -> None:
    steps = 1500
    stage_values = {'mode': 'lockstep', 'initial_force_n': 0.3, 'wait_for_controller_s': 30.0}
    controller_values = {'controller': 'ttca', 'reference.frequency_hz': 1.0, 'use_sim_time': True}
    with graph() as g:
        wrenches = g.collect(WrenchStamped, 'force_torque_sensor_broadcaster/wrench')
        joints = g.collect(JointState, 'joint_states')
        states = g.collect_states('outer_force_controller/state')
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=overrides(CONTROLLER_PARAMS, 'outer_force_controller', controller_values),
            )
        )
        g.spin_for(0.2)
        g.add(StageNode(context=g.context, parameter_overrides=overrides(STAGE_PARAMS, 'sim_stage', stage_values)))
        assert g.spin_until(lambda: len(states) >= steps, 120.0), f'{len(states)} states'
    stage = load_stage(FILES, overrides={'initial_force_n': 0.3})
    law = load_controller(FILES, overrides={'controller': 'ttca', 'reference.frequency_hz': 1.0})
    offline = simulate([stage.scenario(law, steps * stage.dt_s)])
    data = np.array([s for s in states[:steps]])
    index = np.round(data[:, FIELD['stamp_s']] / stage.dt_s).astype(int)
    assert index.tolist() == list(range(steps))
    reading = np.array([w.wrench.force.z for w in wrenches[:steps]])
    position = np.array([j.position[0] for j in joints[:steps]])
    assert np.max(np.abs(reading - offline.measured_n[0])) <= 1e-9
    assert np.max(np.abs(data[:, FIELD['xd_dot_m_per_s']] - offline.command_m_per_s[0])) <= 1e-9
    assert np.max(np.abs(data[:, FIELD['gamma_hat_m_per_n']] - offline.gamma_hat[0])) <= 1e-9
    assert np.max(np.abs(position - offline.position_m[0])) <= 1e-12


def test_lockstep_stage_free_runs_without_a_controller_and_reports_a_stalled_one() -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    with graph() as g:
        clocks = g.collect(Clock, '/clock')
        diagnostics = g.collect(DiagnosticArray, '/diagnostics')
        g.add(
            StageNode(
                context=g.context,
                parameter_overrides=overrides(
                    STAGE_PARAMS, 'sim_stage', {'mode': 'lockstep', 'lockstep_timeout_s': 0.2}
                ),
            )
        )
        assert g.spin_until(lambda: len(clocks) > 50, 20.0), 'no free-running clock'
        times = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
        assert times == sorted(times) and times[1] - times[0] == 1_000_000
        # A "controller" that subscribes and publishes but never answers: the stage must wait
        # for it and report the stall, not hang silently or run on.
        g.probe.create_subscription(WrenchStamped, 'force_torque_sensor_broadcaster/wrench', lambda _: None, 10)
        g.probe.create_publisher(Float64MultiArray, 'velocity_controller/commands', 10)

        def stalled() -> bool:
            return any(s.name == 'sim_stage: loop' and 'stalled' in s.message for d in diagnostics for s in d.status)

        assert g.spin_until(stalled, 20.0), 'no stall reported'
        frozen = len(clocks)
        g.spin_for(0.3)
        assert len(clocks) == frozen, 'lockstep must not advance without the answer'


def test_controller_refuses_a_k_f_above_the_pi_servo_limit() -> None:
    servo = {
        'servo.inner_loop': 'pi',
        'servo.mass_kg': 412.0,
        'servo.k_v_ns_per_m': 30000.0,
        'servo.k_i_n_per_m': 4e6,
        'k_f': 1.0,
    }
    with graph() as g:
        g.add(
            OuterForceController(
                context=g.context, parameter_overrides=overrides(CONTROLLER_PARAMS, 'outer_force_controller', servo)
            )
        )
        result = g.set_parameters('outer_force_controller', {'k_f': 2.0})[0]
        assert not result.successful
        assert 'k_f = 2.0 is at or above 1.84616, the stability limit of the PI servo' in result.reason
        assert g.set_parameters('outer_force_controller', {'k_f': 1.8})[0].successful
        assert g.get_parameters('outer_force_controller', ['k_f']) == [1.8]


def test_a_safe_stop_in_lockstep_keeps_one_step_per_sample() -> None:
    """The stopped controller's watchdog zeros must not step the stage on their own."""
    from rosgraph_msgs.msg import Clock

    with graph() as g:
        clocks = g.collect(Clock, '/clock')
        states = g.collect_states('outer_force_controller/state')
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=overrides(
                    CONTROLLER_PARAMS, 'outer_force_controller', {'force_limit_n': 0.35, 'use_sim_time': True}
                ),
            )
        )
        g.spin_for(0.2)
        g.add(
            StageNode(
                context=g.context,
                parameter_overrides=overrides(
                    STAGE_PARAMS,
                    'sim_stage',
                    {'mode': 'lockstep', 'initial_force_n': 0.3, 'wait_for_controller_s': 30.0},
                ),
            )
        )
        assert g.spin_until(lambda: len(states) >= 1500, 120.0)
        g.spin_for(0.2)
    data = np.array(states)
    stop = data[:, FIELD['stop']]
    assert 4.0 in stop, 'the over-force stop must have tripped'
    assert np.all(data[stop == 4.0, FIELD['xd_dot_m_per_s']] == 0.0)
    index = np.round(data[:, FIELD['stamp_s']] / 1e-3).astype(int)
    assert index.tolist() == list(range(len(index)))
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
    assert stamps == [n * 1_000_000 for n in range(len(stamps))]
    assert len(stamps) - len(index) <= 1


def test_a_paused_lockstep_stage_holds_until_released_and_the_run_is_unchanged() -> None:
    stage_values = {'mode': 'lockstep', 'initial_force_n': 0.3, 'wait_for_controller_s': 0.2, 'paused': True}
    controller_values = {'controller': 'ttca', 'reference.frequency_hz': 1.0, 'use_sim_time': True}
    with graph() as g:
        wrenches = g.collect(WrenchStamped, 'force_torque_sensor_broadcaster/wrench')
        states = g.collect_states('outer_force_controller/state')
        g.add(StageNode(context=g.context, parameter_overrides=overrides(STAGE_PARAMS, 'sim_stage', stage_values)))
        g.spin_for(0.5)  # longer than wait_for_controller_s: a paused stage does not free-run
        assert wrenches == []
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=overrides(CONTROLLER_PARAMS, 'outer_force_controller', controller_values),
            )
        )
        g.spin_for(0.5)
        assert wrenches == [], 'nothing is published while paused'
        assert all(r.successful for r in g.set_parameters('sim_stage', {'paused': False}))
        assert g.spin_until(lambda: len(states) >= 300, 60.0)
        assert all(r.successful for r in g.set_parameters('sim_stage', {'paused': True}))
        g.spin_for(0.3)
        held = len(wrenches)
        g.spin_for(0.5)
        assert len(wrenches) == held, 'a stage paused mid-run publishes nothing more'
        assert all(r.successful for r in g.set_parameters('sim_stage', {'paused': False}))
        assert g.spin_until(lambda: len(states) >= held + 300, 60.0)
    stamps = [w.header.stamp.sec * 10**9 + w.header.stamp.nanosec for w in wrenches]
    assert stamps == [n * 1_000_000 for n in range(len(stamps))], 'no sample lost or repeated over the pause'
    data = np.array(states)
    assert np.round(data[:, FIELD['stamp_s']] * 1000).astype(int).tolist() == list(range(len(states)))


def test_a_realtime_stage_refuses_to_pause_and_says_why() -> None:
    with graph() as g:
        g.add(StageNode(context=g.context, parameter_overrides=overrides(STAGE_PARAMS, 'sim_stage', {})))
        (result,) = g.set_parameters('sim_stage', {'paused': True})
        assert not result.successful
        assert "paused = True needs mode 'lockstep'" in result.reason
        assert g.get_parameters('sim_stage', ['paused']) == [False]


def test_a_realtime_stage_keeps_its_deadlines_on_its_timer_s_grid() -> None:
    # Every wake-up of the timer must find its tick due: a deadline one period after tick 0's
    # wake-up (which comes after the timer's due time) lies behind the timer's next due time,
    # and a wake-up sooner after it than tick 0's left its tick a whole period late.
    with graph() as g:
        stage = g.add(StageNode(context=g.context, parameter_overrides=overrides(STAGE_PARAMS, 'sim_stage', {})))
        pacer = stage._pacer
        assert g.spin_until(lambda: pacer._deadline_ns != 0, 30.0), 'tick 0'
        # The time to the call first, the clock after it: the sum is at or past the due time, as
        # the pacer's (clock first) is at or before it; the other order lost a few microseconds.
        until_ns = pacer._timer.time_until_next_call()
        next_due_ns = time.monotonic_ns() + until_ns
        assert pacer._deadline_ns <= next_due_ns


def test_hold_at_s_ends_a_lockstep_run_after_exactly_that_many_samples() -> None:
    stage_values = {'mode': 'lockstep', 'initial_force_n': 0.3, 'wait_for_controller_s': 30.0, 'hold_at_s': 0.25}
    controller_values = {'controller': 'ttc', 'use_sim_time': True}
    with graph() as g:
        wrenches = g.collect(WrenchStamped, 'force_torque_sensor_broadcaster/wrench')
        states = g.collect_states('outer_force_controller/state')
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=overrides(CONTROLLER_PARAMS, 'outer_force_controller', controller_values),
            )
        )
        g.add(StageNode(context=g.context, parameter_overrides=overrides(STAGE_PARAMS, 'sim_stage', stage_values)))
        assert g.spin_until(lambda: len(states) >= 250, 60.0)
        g.spin_for(0.5)
        assert len(wrenches) == len(states) == 250
        assert all(r.successful for r in g.set_parameters('sim_stage', {'hold_at_s': 0.3}))
        assert g.spin_until(lambda: len(states) >= 300, 60.0)
        g.spin_for(0.3)
        assert len(wrenches) == len(states) == 300, 'raising hold_at_s releases the stage up to the new time'

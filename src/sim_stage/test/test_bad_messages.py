"""Malformed messages on every subscribed topic change nothing, and each is named in one log line.

Each node runs twice as real processes, side by side in two namespaces: ``/clean`` gets a
clean input stream, ``/dirty`` the same stream with bad messages in between. The test drives
both sample by sample (it is the sensor and /clock for the controllers, the controller for
the lockstep stages), and what the two publish must be bit-identical: any state a bad message
had changed would show. The recorder subscribes to every topic too, but raw: it writes bytes
and never decodes them, so there is nothing it could misread.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

import pytest
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from force_control.core.safety import StopReason
from force_control.protocol import parse_sample_echo, sample_echo
from force_control.ros.stamps import to_time
from force_control_bags.run import FIELD
from rosgraph import RELIABLE, Processes, graph, hear_each_other

NAMESPACES = ('clean', 'dirty')
START_NS = 60_000_000_000  # the seconds before it are hear_each_other's
SAMPLES = 300


def wrench(stamp_ns: int, force_n: float, frame_id: str = 'ft_sensor') -> WrenchStamped:
    message = WrenchStamped()
    message.header.stamp = to_time(stamp_ns)
    message.header.frame_id = frame_id
    message.wrench.force.z = force_n
    return message


def command(values: list[float], label: str | None) -> Float64MultiArray:
    message = Float64MultiArray(data=values)
    if label is not None:
        message.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    return message


def assert_one_line_each(log: str, reasons: list[str]) -> None:
    for reason in reasons:
        lines = [line for line in log.splitlines() if reason in line]
        assert len(lines) == 1, f'{reason!r}: {len(lines)} log lines (throttled to one) in\n{log}'
    assert 'Traceback' not in log, log


def test_bad_wrenches_change_nothing_in_the_controller(procs: Processes) -> None:
    for ns in NAMESPACES:
        procs.start(
            'outer_force_controller',
            *('-r', f'__ns:=/{ns}', '-r', f'/diagnostics:=/{ns}/diagnostics', '-p', 'use_sim_time:=true'),
            name=f'controller_{ns}',
        )
    with graph() as g:
        clock = g.probe.create_publisher(Clock, '/clock', RELIABLE)
        to = {
            ns: g.probe.create_publisher(WrenchStamped, f'/{ns}/force_torque_sensor_broadcaster/wrench', RELIABLE)
            for ns in NAMESPACES
        }
        states = {ns: g.collect_states(f'/{ns}/outer_force_controller/state') for ns in NAMESPACES}
        commands = {ns: g.collect(Float64MultiArray, f'/{ns}/velocity_controller/commands') for ns in NAMESPACES}
        assert g.spin_until(
            lambda: g.collectors_matched() and all(p.get_subscription_count() for p in to.values()), 30.0
        ), 'the controllers did not come up'
        hear_each_other(g, clock, [f'/{ns}/diagnostics' for ns in NAMESPACES], START_NS)
        stamps = [START_NS + i * 1_000_000 for i in range(SAMPLES)]
        bad_at = {50: 'garbage', 80: 'frame', 110: 'repeat', 140: 'back'}
        for i, stamp in enumerate(stamps):
            force = 0.3 + 0.05 * math.sin(i / 20)
            clock.publish(Clock(clock=to_time(stamp)))
            kind = bad_at.get(i)
            if kind == 'garbage':
                to['dirty'].publish(b'\x00\x01\x00\x00' + struct.pack('<i', 7))  # a truncated header
            elif kind == 'frame':
                to['dirty'].publish(wrench(stamp, 1.0, frame_id='world'))
            for ns in NAMESPACES:
                to[ns].publish(wrench(stamp, force))
            if kind == 'repeat':
                to['dirty'].publish(wrench(stamp, 1.0))
            elif kind == 'back':  # out of order: not controlled, the held command answers it
                to['dirty'].publish(wrench(stamps[i - 5], 1.4))
            assert g.spin_until(lambda n=i + 1: all(len(states[ns]) >= n for ns in NAMESPACES), 10.0), f'sample {i}'
        g.spin_for(0.2)
        clean = [list(s) for s in states['clean']]
        dirty = [list(s) for s in states['dirty']]
        assert len(clean) == SAMPLES and clean == dirty, 'every state identical, none for a bad wrench'
        assert min(s[FIELD['f_n']] for s in clean) > 0.2 and all(s[FIELD['stop']] == 0 for s in clean)
        # Commands by the sample they answer (the probe may miss a first one, sent before its match).
        clean_answers = {parse_sample_echo(c.layout.dim[0].label): list(c.data) for c in commands['clean']}
        dirty_answers: dict[int | None, list[float]] = {}
        for c in commands['dirty']:
            dirty_answers.setdefault(parse_sample_echo(c.layout.dim[0].label), list(c.data))
        common = clean_answers.keys() & dirty_answers.keys()
        assert len(common) >= SAMPLES - 1 and all(clean_answers[k] == dirty_answers[k] for k in common)
        again = [list(c.data) for c in commands['dirty'] if c.layout.dim[0].label == sample_echo(stamps[135])]
        assert len(again) == 2, 'sample 135 answered in its turn, and again when it came back out of order'
        assert again[1] == clean_answers[stamps[140]], 'the out-of-order sample is answered with the held command'

        # A non-finite force is not bad input but a sensor fault: the latched safe stop.
        stamp = stamps[-1] + 1_000_000
        clock.publish(Clock(clock=to_time(stamp)))
        to['dirty'].publish(wrench(stamp, math.nan))
        assert g.spin_until(lambda: len(states['dirty']) >= SAMPLES + 1, 10.0)
        to['dirty'].publish(wrench(stamp + 1_000_000, 0.3))
        assert g.spin_until(lambda: len(states['dirty']) >= SAMPLES + 2, 10.0)
        assert [s[FIELD['stop']] for s in states['dirty'][-2:]] == [StopReason.NON_FINITE] * 2
        assert [s[FIELD['xd_dot_m_per_s']] for s in states['dirty'][-2:]] == [0.0, 0.0]
    assert_one_line_each(
        procs.log('controller_dirty'),
        [
            'ignored a wrench: malformed',
            "ignored a wrench in frame 'world': expected 'ft_sensor'",
            'ignored a repeated wrench',
            f'ignored a wrench stamped {stamps[135]} ns, before the last one',
        ],
    )
    assert 'ignored' not in procs.log('controller_clean')


def test_bad_velocity_commands_change_nothing_in_the_stage(procs: Processes) -> None:
    for ns in NAMESPACES:
        procs.start(
            'sim_stage',
            '-r',
            f'__ns:=/{ns}',
            '-p',
            'mode:=lockstep',
            '-p',
            'wait_for_controller_s:=60.0',
            '-p',
            'lockstep_timeout_s:=60.0',
            name=f'stage_{ns}',
        )
    with graph() as g:
        to = {
            ns: g.probe.create_publisher(Float64MultiArray, f'/{ns}/velocity_controller/commands', RELIABLE)
            for ns in NAMESPACES
        }
        wrenches = {ns: g.collect(WrenchStamped, f'/{ns}/force_torque_sensor_broadcaster/wrench') for ns in NAMESPACES}
        joints = {ns: g.collect(JointState, f'/{ns}/joint_states') for ns in NAMESPACES}
        # Sample -> the bad messages sent before its answer, given its echo and an older sample's.
        bad_at: dict[int, Callable[[str, str], list[Any]]] = {
            20: lambda now, old: [command([], None)],  # an empty Float64MultiArray
            40: lambda now, old: [command([], 'sample_ns=0')],
            60: lambda now, old: [command([math.nan], now)],
            80: lambda now, old: [command([0.1, 0.2], now), command([math.inf], now)],
            100: lambda now, old: [command([0.9], old)],  # the answer to an older sample: stamps going back
            120: lambda now, old: [b'\x00\x01\x00\x00\x05\x00\x00\x00ab'],  # truncated bytes
        }
        for i in range(SAMPLES):
            assert g.spin_until(lambda n=i + 1: all(len(wrenches[ns]) >= n for ns in NAMESPACES), 30.0), f'sample {i}'
            stamps = {
                ns: wrenches[ns][i].header.stamp.sec * 10**9 + wrenches[ns][i].header.stamp.nanosec for ns in NAMESPACES
            }
            assert stamps['clean'] == stamps['dirty']
            now = sample_echo(stamps['clean'])
            for bad in bad_at.get(i, lambda *_: [])(now, sample_echo(stamps['clean'] - 10 * 1_000_000)):
                to['dirty'].publish(bad)
            good = command([0.002 * math.sin(i / 30)], now)
            for ns in NAMESPACES:
                to[ns].publish(good)
        g.spin_for(0.2)
        assert all(len(wrenches[ns]) == SAMPLES + 1 for ns in NAMESPACES), 'no bad command advanced a stage'
        assert all(len(joints[ns]) == SAMPLES + 1 for ns in NAMESPACES)
        clean = [(j.position[0], j.velocity[0], j.effort[0]) for j in joints['clean']]
        dirty = [(j.position[0], j.velocity[0], j.effort[0]) for j in joints['dirty']]
        assert clean == dirty, 'the axis moved exactly as without the bad commands'
        assert len({p for p, _, _ in clean}) > SAMPLES // 2, 'the commands did move the axis'
        assert [w.wrench.force.z for w in wrenches['clean']] == [w.wrench.force.z for w in wrenches['dirty']]
    log = procs.log('stage_dirty')
    assert_one_line_each(
        log,
        [
            'ignored a velocity command: malformed',
            'ignored a velocity command with 0 elements [',
            'of nan m/s',
            'ignored a command for sample 90: awaiting 100',
        ],
    )
    assert log.count('ignored a velocity command') == 3, 'throttled: one line per kind of fault'
    assert 'ignored' not in procs.log('stage_clean')


def twist(stamp_ns: int, linear: tuple[float, float, float], frame_id: str = 'ft_sensor') -> TwistStamped:
    message = TwistStamped()
    message.header.stamp = to_time(stamp_ns)
    message.header.frame_id = frame_id
    message.twist.linear.x, message.twist.linear.y, message.twist.linear.z = linear
    return message


# Per interface: the topic, the message type, a good command for sample i stamped ``stamp``,
# the bad ones (sample -> messages, given the sample's stamp) and the log lines they must cause.
POSITION_BAD: dict[int, Callable[[int], list[Any]]] = {
    20: lambda stamp: [command([], sample_echo(stamp))],
    40: lambda stamp: [command([0.001, 0.002], sample_echo(stamp))],  # two joints' positions for a one-joint axis
    60: lambda stamp: [command([math.nan], sample_echo(stamp))],
    80: lambda stamp: [command([0.9], sample_echo(stamp - 10_000_000))],  # an older sample's answer
}
TWIST_BAD: dict[int, Callable[[int], list[Any]]] = {
    20: lambda stamp: [twist(stamp, (0.0, 0.0, 0.5), frame_id='world')],
    40: lambda stamp: [twist(stamp, (0.1, 0.0, 0.01))],  # off the stage's axis
    60: lambda stamp: [twist(stamp, (0.0, 0.0, math.nan))],
    80: lambda stamp: [twist(stamp - 10_000_000, (0.0, 0.0, 0.9))],  # an older sample's stamp
    100: lambda stamp: [b'\x00\x01\x00\x00\x05\x00\x00\x00ab'],
}
INTERFACES: dict[str, tuple[str, Any, Callable[[int, int], Any], dict[int, Callable[[int], list[Any]]], list[str]]] = {
    'position': (
        'forward_position_controller/commands',
        Float64MultiArray,
        lambda i, stamp: command([0.002 * math.sin(i / 30)], sample_echo(stamp)),
        POSITION_BAD,
        [
            'ignored a position command with 0 elements',
            'of nan m:',
            'ignored a command for sample 70: awaiting 80',
        ],
    ),
    'twist': (
        'servo_node/delta_twist_cmds',
        TwistStamped,
        lambda i, stamp: twist(stamp, (0.0, 0.0, 0.002 * math.sin(i / 30))),
        TWIST_BAD,
        [
            "ignored a twist in frame 'world': expected 'ft_sensor'",
            'this stage moves along [0.0, 0.0, 1.0] (twist.axis) only',
            'ignored a twist with a non-finite component',
            'ignored a twist: malformed',
        ],
    ),
}


@pytest.mark.parametrize('interface', sorted(INTERFACES))
def test_bad_position_and_twist_commands_change_nothing_in_the_stage(procs: Processes, interface: str) -> None:
    topic, kind, good, bad_at, reasons = INTERFACES[interface]
    for ns in NAMESPACES:
        procs.start(
            'sim_stage',
            *('-r', f'__ns:=/{ns}', '-p', 'mode:=lockstep', '-p', f'servo_interface:={interface}'),
            *('-p', 'wait_for_controller_s:=60.0', '-p', 'lockstep_timeout_s:=60.0'),
            name=f'stage_{ns}',
        )
    with graph() as g:
        to = {ns: g.probe.create_publisher(kind, f'/{ns}/{topic}', RELIABLE) for ns in NAMESPACES}
        wrenches = {ns: g.collect(WrenchStamped, f'/{ns}/force_torque_sensor_broadcaster/wrench') for ns in NAMESPACES}
        joints = {ns: g.collect(JointState, f'/{ns}/joint_states') for ns in NAMESPACES}
        samples = 150
        for i in range(samples):
            assert g.spin_until(lambda n=i + 1: all(len(wrenches[ns]) >= n for ns in NAMESPACES), 30.0), f'sample {i}'
            stamp = wrenches['clean'][i].header.stamp.sec * 10**9 + wrenches['clean'][i].header.stamp.nanosec
            for message in bad_at.get(i, lambda _: [])(stamp):
                to['dirty'].publish(message)
            for ns in NAMESPACES:
                to[ns].publish(good(i, stamp))
        g.spin_for(0.2)
        assert all(len(wrenches[ns]) == samples + 1 for ns in NAMESPACES), 'no bad command advanced a stage'
        clean = [(j.position[0], j.velocity[0], j.effort[0]) for j in joints['clean']]
        dirty = [(j.position[0], j.velocity[0], j.effort[0]) for j in joints['dirty']]
        assert clean == dirty, 'the axis moved exactly as without the bad commands'
        assert len({p for p, _, _ in clean}) > samples // 2, 'the commands did move the axis'
    assert_one_line_each(procs.log('stage_dirty'), reasons)
    assert 'ignored' not in procs.log('stage_clean')

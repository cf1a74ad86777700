"""The sim_arm node in its own process, driven the way a ros2_control arm is: every joint's
command on the forward controllers' topics, labelled with the sample it answers (lockstep).

A commander node in the test answers each wrench with constant joint velocities that move the
tool down onto the plate; the arm's topics are read as a user's tools read them.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from force_control import protocol
from force_control.core.chain import Chain
from force_control_msgs.msg import ArmTruth
from rosgraph import Processes, graph, processes
from sim_stage.arm.arm import Arm
from sim_stage.arm.description import joint_names
from sim_stage.arm.params import ARM

CONFIG = Path(__file__).resolve().parents[1] / 'config'
URDF = (CONFIG / 'sim_arm.urdf').read_text(encoding='utf-8')
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
DOWN = np.array([0.0, 0.0, -0.01, 0.0, 0.0, 0.0])  # 10 mm/s down, base frame


class Commander(Node):
    """Answers each wrench with ``rates`` (rad/s) on forward_velocity_controller/commands, and
    the first ones also with a ``bad`` command each, before it."""

    def __init__(self, context: object, rates: np.ndarray, bad: list[list[float]] | None = None) -> None:
        super().__init__('commander', context=context)
        self._rates = [float(r) for r in rates]
        self._bad = list(bad or [])
        self.pub = self.create_publisher(Float64MultiArray, protocol.JOINT_VELOCITIES_COMMAND_TOPIC, RELIABLE)
        self.create_subscription(WrenchStamped, protocol.WRENCH_TOPIC, self._answer, RELIABLE)
        self.answered = 0

    def _answer(self, wrench: WrenchStamped) -> None:
        stamp = wrench.header.stamp.sec * 1_000_000_000 + wrench.header.stamp.nanosec
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=protocol.sample_echo(stamp), size=6, stride=6)]
        if self._bad:
            self.pub.publish(Float64MultiArray(layout=msg.layout, data=self._bad.pop(0)))
        msg.data = self._rates
        self.pub.publish(msg)
        self.answered += 1


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    with processes(tmp_path) as group:
        yield group


def start_arm(procs: Processes, *args: str) -> None:
    procs.start('sim_arm', '-p', 'mode:=lockstep', '-p', 'servo_interface:=joint_velocities', *args, name='arm')


def test_the_arm_presses_on_the_plate_and_its_wrench_says_the_springs_force(procs: Processes) -> None:
    rates = Arm(ARM.build({})).joint_velocities_for(DOWN)  # at home: straight down, for a while
    start_arm(procs, '-p', 'wait_for_controller_s:=30.0')
    with graph() as g:
        wrenches = g.collect(WrenchStamped, protocol.WRENCH_TOPIC, RELIABLE)
        joints = g.collect(JointState, protocol.JOINT_STATES_TOPIC, RELIABLE)
        truths = g.collect(ArmTruth, '/sim_arm/ground_truth', RELIABLE)
        diagnostics = g.collect(DiagnosticArray, protocol.DIAGNOSTICS_TOPIC)
        # Too short, shoulder_pan past its velocity limit (pi rad/s), a NaN: each ignored, the
        # good command of the same sample taken.
        bad = [[0.1] * 5, [4.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, float('nan'), 0.0, 0.0, 0.0, 0.0]]
        commander = g.add(Commander(g.context, rates, bad=bad))
        assert g.spin_until(lambda: commander.answered >= 500, 120.0), procs.log('arm')
        # Latched: a subscriber that comes after the description was published still gets it.
        late = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        description = g.collect(String, protocol.ROBOT_DESCRIPTION_TOPIC, late)
        assert g.spin_until(lambda: bool(description), 10.0)
        assert g.spin_until(lambda: any(status_value(d, 'ignored_messages') for d in diagnostics), 10.0)
    assert description[0].data == URDF
    assert tuple(joints[-1].name) == joint_names() and len(joints[-1].position) == 6
    assert wrenches[-1].header.frame_id == 'tool0'
    # 500 samples at 500 Hz and 10 mm/s: 10 mm down onto a plate 2 mm below the tip.
    truth = {stamp_of(t.header): t for t in truths}
    wrench = next(w for w in reversed(wrenches) if stamp_of(w.header) in truth)
    true = truth[stamp_of(wrench.header)]
    assert true.spring_force_n > 20.0
    # The plate pushes the tool up: -z of tool0, which points down; the wrench is the truth
    # through the sensor model (noise 0.05 N, a 6 mN converter step).
    assert -true.contact_force_n.z == pytest.approx(true.spring_force_n, rel=0.1)
    assert wrench.wrench.force.z == pytest.approx(true.contact_force_n.z, abs=0.5)
    log = procs.log('arm')
    assert 'ignored a joint_velocities command with 5 elements: expected 6' in log
    assert 'shoulder_pan_joint = 4 rad/s is above its velocity limit 3.14159 rad/s' in log, log
    assert 'ignored a joint_velocities command of [0.0, nan, 0.0, 0.0, 0.0, 0.0] rad/s: expected finite values' in log
    assert max(status_value(d, 'ignored_messages') for d in diagnostics) == 3


def test_every_published_quantity_of_a_sample_is_of_one_instant(procs: Processes) -> None:
    """The forward kinematics of each sample's published joint positions is its ground truth's
    tip, to 1 um, while every joint moves (up to 0.5 rad/s): MuJoCo's poses after ``mj_step``
    belong to the state before its last substep (at these rates 119 um off, measured), so the
    arm brings them forward before it samples."""
    rates = np.array([0.3, -0.2, 0.25, 0.4, -0.3, 0.5])
    start_arm(procs, '-p', 'wait_for_controller_s:=30.0')
    with graph() as g:
        joints = g.collect(JointState, protocol.JOINT_STATES_TOPIC, RELIABLE)
        truths = g.collect(ArmTruth, '/sim_arm/ground_truth', RELIABLE)
        commander = g.add(Commander(g.context, rates))
        assert g.spin_until(lambda: commander.answered >= 300, 120.0), procs.log('arm')
        g.spin_for(0.2)
    chain = Chain(URDF, 'base_link', 'tool_tip')
    truth = {stamp_of(t.header): t for t in truths}
    compared = []
    for state in joints:
        tip = truth.get(stamp_of(state.header))
        if tip is not None:
            chain.update(np.array(state.position))
            p = tip.tip_position_m
            compared.append(float(np.linalg.norm(chain.position - np.array([p.x, p.y, p.z]))))
    moved = np.abs(np.array(joints[-1].position) - np.array(joints[0].position)).max()
    assert len(compared) >= 250 and moved > 0.1
    assert max(compared) < 1e-6, f'{max(compared) * 1e6:.3g} um'


def test_in_real_time_a_refused_twist_moves_nothing_and_with_no_command_the_arm_holds(procs: Processes) -> None:
    """Through the twist stand-in, as MoveIt Servo is driven: twists in an unknown frame or not
    finite are counted and move nothing; a good one moves the arm; when they stop, the command
    timeout (50 ms) holds it where it is."""
    procs.start('sim_arm', '-p', 'servo_interface:=twist', '-p', 'command_timeout_ms:=50.0', name='arm')
    with graph() as g:
        joints = g.collect(JointState, protocol.JOINT_STATES_TOPIC, RELIABLE)
        diagnostics = g.collect(DiagnosticArray, protocol.DIAGNOSTICS_TOPIC)
        pub = g.add(Node('servo_client', context=g.context)).create_publisher(
            TwistStamped, protocol.TWIST_COMMAND_TOPIC, RELIABLE
        )
        assert g.spin_until(lambda: bool(joints) and pub.get_subscription_count() > 0, 60.0), procs.log('arm')

        def send(frame: str, up_m_per_s: float, count: int) -> None:
            for _ in range(count):
                twist = TwistStamped()
                twist.header.frame_id = frame
                twist.twist.linear.z = up_m_per_s
                pub.publish(twist)
                g.spin_for(0.004)

        def heard_after(stamp_ns: int) -> bool:
            return bool(joints) and stamp_of(joints[-1].header) > stamp_ns

        start = np.array(joints[-1].position)
        send('world', 0.01, 50)
        send('base_link', float('nan'), 50)
        assert g.spin_until(
            lambda: max((status_value(d, 'ignored_messages') for d in diagnostics), default=0) >= 100, 10.0
        )
        assert max(np.abs(np.array(j.position) - start).max() for j in joints) < 1e-6, 'a refused twist moved the arm'
        send('base_link', 0.01, 100)  # 10 mm/s up, for a while
        stopped_ns = time.time_ns()
        # 0.5 s of the arm's own time after the last twist: long past its command timeout.
        assert g.spin_until(lambda: heard_after(stopped_ns + 500_000_000), 30.0), procs.log('arm')
    moved = np.array(joints[-1].position) - start
    assert np.abs(moved).max() > 1e-3, 'the good twist did not move the arm'
    held = [np.array(j.position) for j in joints if stamp_of(j.header) > stopped_ns + 300_000_000]
    assert len(held) > 10
    assert np.abs(held[-1] - held[0]).max() < 1e-5, 'the arm did not hold after its command timeout'
    assert np.abs(np.array(joints[-1].velocity)).max() < 1e-3
    log = procs.log('arm')
    assert "ignored a twist in frame 'world': expected 'base_link' or 'tool0'" in log
    assert 'ignored a twist with a non-finite component' in log


def stamp_of(header: object) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec  # type: ignore[attr-defined]


def status_value(array: DiagnosticArray, key: str) -> float:
    for status in array.status:
        if status.name == 'sim_arm: loop':
            for pair in status.values:
                if pair.key == key:
                    return float(pair.value)
    return 0.0


@pytest.mark.parametrize(
    ('urdf', 'says'),
    [(None, 'cannot be read'), (URDF.replace('"tool0"', '"flange"'), "gives MuJoCo no body 'tool0'")],
    ids=['missing', 'without-tool0'],
)
def test_a_urdf_missing_or_not_the_arms_refuses_to_start_with_one_line(
    procs: Processes, tmp_path: Path, urdf: str | None, says: str
) -> None:
    path = tmp_path / 'arm.urdf'
    if urdf is not None:
        path.write_text(urdf, encoding='utf-8')
    process = procs.start('sim_arm', '-p', f'robot_description_file:={path}', name='arm')
    assert process.wait(timeout=60) == 2
    log = procs.log('arm')
    assert 'robot_description_file' in log and says in log and 'Traceback' not in log, log

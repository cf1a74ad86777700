"""The ``outer_force_controller`` node: SPR/TTC/TTCA around a position- or velocity-controlled arm.

Event-driven: every ``force_torque_sensor_broadcaster/wrench`` sample (the force is its
projection on ``force_axis``, default +z) runs one law step and publishes the arm's command on
the ``command_interface``'s topic (force_control.ros.arm_io: a joint velocity on
``velocity_controller/commands``, a joint position on ``forward_position_controller/commands``
integrated from ``/joint_states``, a twist on ``servo_node/delta_twist_cmds``, or every joint of
an N-joint arm - ``joint_positions`` on ``forward_position_controller/commands``,
``joint_velocities`` on ``forward_velocity_controller/commands`` - made from the URDF on
``/robot_description`` and ``/joint_states`` by force_control.core.joint_command), then one
state message on ``~/state`` (force_control_msgs/ControllerState). When it
falls behind in real time, every waiting sample is safety-checked but only the newest runs the
law (the others are counted as ``skipped_samples`` on /diagnostics); in real time the wrench
is read best effort, under sim time reliably. The
reference runs on the samples' stamps: t = stamp - stamp of the first sample after start,
reset or a reference change, so the node is as deterministic as its input.

Bad input changes nothing and says why in the log (throttled): bytes that are not a
WrenchStamped, a wrench in a frame other than ``sensor_frame_id``, a repeated stamp. A sample
stamped before the last one is not controlled but answered with the command already held; a
second one that follows it, more than ``sensor_timeout_ms`` back, is a new time base (a
restarted lockstep stage, a looped bag) and restarts the law and the reference. Every reading
is safety-checked whatever its stamp. Under sim time the first sample waits (at most
``OUTPUT_MATCH_TIMEOUT_S``) until the command and state publishers have matched every
subscription the graph shows (force_control.ros.matching): a lockstep stage or a recorder must
not lose the answer to sample 0.

Every parameter of ``force_control.params.CONTROLLER_PARAMS`` is declared with its range;
``controller``, the gains and ``reference.*`` may change while running (bumpless: the
feed-forward blends over ``blend_time_s``); an invalid set is rejected with a reason and
changes nothing (a k_f the sampled loop diverges with among them, force_control.config). What
is accepted but likely wrong - a loop gain between 1 and 2, TTC with gamma = 0 - is warned at
start and when a change makes it so; TTCA's estimate resting at a projection bound is a
throttled warning and a WARN on /diagnostics (``gamma_hat_at_bound``).

Safety: a stale force (none within ``sensor_timeout_ms``), a non-finite reading, a reading at
the sensor range or above ``force_limit_n`` latches a safe stop: zero velocity from then on,
the reason on /diagnostics and in the log, until ``~/reset`` (std_srvs/Trigger). So does
another node publishing on the command topic (force_control.ros.commanders): two commanders
fight; a reset is refused while it is there. It is found in the graph every
``COMMANDER_CHECK_S``, or the moment it matches the node's watch on its own command topic,
however briefly it lives (a ``ros2 topic pub --once``). A reset while
the force is still over the limit retracts the axis at ``retract_speed_m_per_s`` until the force
is inside the limits, then control resumes (``stop`` holds the reason meanwhile, ``flags`` has
FLAG_RETRACTING). The stale watch arms on the first sample. However the node ends (Ctrl-C,
SIGTERM, an error), its last command is the safe one (``close``). ``~/tare``
zeroes the sensor bias from the last ``tare_samples`` readings, out of contact only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from force_control import layouts, protocol
from force_control.config import CONTROLLER, config_warnings, resting_bound_text
from force_control.core.chain import Chain, ChainError
from force_control.core.command import project
from force_control.core.controller import ControllerConfig, ControllerCore
from force_control.core.joint_command import JointCommand
from force_control.core.safety import StopReason
from force_control.errors import ForceControlError
from force_control.params import NODE_NAME
from force_control.paramspec import Table, Values
from force_control.ros.arm_io import ArmOutput, JointStates, RobotDescription
from force_control.ros.commanders import COMMANDER_CHECK_S, CommandWatch, describe, other_commanders, unnamed
from force_control.ros.desired_wrench import DesiredWrench, read_wrench
from force_control.ros.diagnostics import IgnoredInput, make_diagnostics
from force_control.ros.exiting import EXIT_BUDGET, LAST_SAMPLE_FLOOR_S
from force_control.ros.loop import run_node
from force_control.ros.matching import wait_for_writers
from force_control.ros.motion_input import MotionInput
from force_control.ros.parameters import ParameterGuard, declare
from force_control.ros.rclpy_internals import raw_publisher, take_entered
from force_control.ros.scheduling import schedule_process
from force_control.ros.stream_read import StampedVectorsReader
from force_control.ros.usage import NodeUsage
from force_control.ros.wire import ControllerStateEncoder, Vector3Encoder
from force_control_msgs.msg import ControllerState

# At exit, how long to wait for every subscriber to acknowledge the safe command (wall s). The
# sample itself is on the wire within milliseconds (the wait also covers an asynchronous
# publication mode's send), but Fast DDS acknowledges on its writer's heartbeat, by default
# every 3 s (measured 0-2.7 s): a ros2_control arm or MoveIt Servo has it long before the ack,
# and an exit should not take seconds, so the wait is bounded and an unconfirmed one is said.
# It is cut further to what the exit's budget leaves (force_control.ros.exiting): an exit that
# began long before the loop ended (a stalled callback, Ctrl-C while starting) waits only the
# floor that keeps the command on offer to a reader a loaded machine starves.
EXIT_ACK_TIMEOUT_S = 1.0
# Under sim time, how long the first sample waits for the outputs' matches (wall s).
OUTPUT_MATCH_TIMEOUT_S = 2.0
# How often, at most, the log repeats that TTCA's estimate rests at a projection bound (ns of
# the node clock: sim time under use_sim_time, so a lockstep run logs the same lines every time).
BOUND_LOG_PERIOD_NS = 10_000_000_000
DATA_QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}


class OuterForceController(Node):
    """The controller node: wrench bytes in, the core's command and state out."""

    def __init__(self, table: Table[ControllerConfig] = CONTROLLER, **kwargs: Any) -> None:
        """``table``: the parameter rows and the configuration they build (force_control.config's;
        a table extended by rows of a user's own, with a configuration that holds their fields)."""
        super().__init__(NODE_NAME, **kwargs)
        values = declare(self, table.rows)
        config = table.build(values)
        v = Values(values)
        self._scheduling, refused = schedule_process(
            v.integer('sched_priority'), v.integer('cpu_affinity'), v.integer('receive_priority')
        )
        if refused:
            self.get_logger().warn(self._scheduling)
        self._frame_id = v.text('sensor_frame_id')
        self._force_axis = config.force_axis
        self._interface = config.command.interface
        self._ignored = IgnoredInput(self)
        self._core = ControllerCore(config)
        self._core.warm_up()
        self._guard = ParameterGuard(self, table.rows, values, table.build, self._apply, errors=(ForceControlError,))

        # The subscription first: a lockstep stage starts once it sees the command publisher.
        # Raw: the wrench is read from its CDR bytes and commands and state are written as CDR
        # (force_control.ros.wire), a fifth of rclpy's conversion time. Under sim time (lockstep,
        # a replayed bag) every sample must be answered: reliable. In real time only the newest
        # matters, and a reliable reader that lost samples (its process stalled, its socket
        # overflowed) would hold every newer one back until the repair: best effort.
        # use_sim_time is chosen at start-up only (force_control.ros.parameters refuses a live change).
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        wrench_qos = QoSProfile(
            depth=protocol.DATA_HISTORY_DEPTH,
            reliability=(ReliabilityPolicy.RELIABLE if self._sim_time else ReliabilityPolicy.BEST_EFFORT),
        )
        self._wrench_reader = StampedVectorsReader(layouts.WRENCH_STAMPED)
        self._wrench_qos = wrench_qos
        # The joint interfaces subscribe once their chain is known (_on_urdf): a lockstep arm
        # steps once it sees a controller reading its wrench, and a sample that came before the
        # chain could not be answered - the arm would wait for that answer for ever.
        self._wrench_sub: Subscription | None = None
        if not config.command.kinematic:
            self._subscribe_wrench()
        self._state_wire = ControllerStateEncoder(self._frame_id)
        self._arm = ArmOutput(self, config.command)
        publisher = self._arm.publisher
        CommandWatch(self, publisher.msg_type, publisher.topic_name, lambda: self._watch_commanders(matched=True))
        # The joints the command is made from: one (position), or the chain's (joint interfaces).
        self._joints: JointStates | None = None
        self._description: RobotDescription | None = None
        timeout_ns = round(v.number('position.joint_state_timeout_s') * 1e9)
        if self._interface == 'position':
            name = v.text('position.joint_name')
            self._joints = JointStates(self, (name,), 'position.joint_name', timeout_ns, self._ignored.warn)
        elif config.command.kinematic:
            source = f'the chain from arm.base_frame to sensor_frame_id = {self._frame_id!r}'
            self._joints = JointStates(self, (), source, timeout_ns, self._ignored.warn)
            self._description = RobotDescription(
                self,
                v.text('arm.robot_description_file'),
                round(v.number('arm.robot_description_timeout_s') * 1e9),
                self._on_urdf,
            )
        self._state_pub = self.create_publisher(ControllerState, protocol.CONTROLLER_STATE_TOPIC, DATA_QOS)
        self._publish_state = raw_publisher(self._state_pub)
        # normal.tracking's estimate of the surface's outward normal, in the arm's base frame.
        self._normal_wire = Vector3Encoder(config.arm.base_frame)
        self._publish_normal: Callable[[bytes], None] = lambda _: None
        if config.normal.tracking:
            normal_pub = self.create_publisher(Vector3Stamped, protocol.SURFACE_NORMAL_TOPIC, DATA_QOS)
            self._publish_normal = raw_publisher(normal_pub)
        self._outputs_matched = False  # the first sample's wait for them is over
        self._diag_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSTICS_TOPIC, 10)
        self._desired = DesiredWrench(self, self._core, self._frame_id, self._force_axis, self._ignored)
        self._motion: MotionInput | None = None
        if config.command.kinematic:
            self._motion = MotionInput(self, lambda: self._core.motion, self._ignored.warn, self._sim_time)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/tare', self._on_tare)
        self.create_timer(self._core.watch_period_ns / 1e9, self._watch_sensor)
        self.create_timer(1.0, self._publish_diagnostics)
        self._commanders_named = True  # the other commanders of the latched stop were named
        self.create_timer(COMMANDER_CHECK_S, self._watch_commanders)
        if self._description is not None:
            self._description.start()
        self.get_logger().info(
            f'{config.law.controller} k_f = {config.law.k_f:g}, reference '
            f'{config.reference.type}; {self._interface} commands on {self._arm.topic}; waiting for '
            f'{protocol.WRENCH_TOPIC}; {self._scheduling}'
        )
        self._warned = config_warnings(config)
        for warning in self._warned:
            self.get_logger().warn(warning)
        self._bound_said_ns: int | None = None  # when the log last said the estimate rests at a bound

    @property
    def config(self) -> ControllerConfig:
        """The configuration the controller runs with now (live changes included)."""
        return self._core.config

    def _apply(self, config: ControllerConfig, changed: set[str]) -> None:
        self._core.configure(config)
        # Once each: what the change made so, not what it left as it was.
        warnings = config_warnings(config)
        for warning in warnings:
            if warning not in self._warned:
                self.get_logger().warn(warning)
        self._warned = warnings

    def _on_urdf(self, urdf: str) -> None:
        """The joint interfaces' arm: its chain from the URDF, or a refusal that says why not."""
        assert self._description is not None and self._joints is not None
        config = self._core.config
        if self._core.joints is not None:
            if urdf != self._core.joints.chain.urdf:
                self.get_logger().warn(
                    f'a new robot description on {self._description.source} while running: '
                    'the joint interfaces keep the first one (restart the controller for the new arm)'
                )
            return
        try:
            chain = Chain(urdf, config.arm.base_frame, self._frame_id)
            in_sensor_frame = config.command.twist_frame_id == self._frame_id
            joints = JointCommand(
                config.arm, chain, self._interface, config.force_axis, config.command.max_lead_m, config.period_s,
                in_sensor_frame,
            )  # fmt: skip
        except ChainError as exc:
            self._description.refuse(f'{exc} ({self._description.source}): the loop is not running')
            return
        joints.warm_up()
        self._core.attach(joints)
        self._joints.expect(chain.joint_names)
        self._arm.resize(chain.joints)
        self._subscribe_wrench()
        self.get_logger().info(
            f'{self._interface}: {chain.joints} joints from {chain.base_frame} to {chain.tip_frame} '
            f'({", ".join(chain.joint_names)}), from {self._description.source}'
        )

    # -- the control cycle --------------------------------------------------------------------

    def _subscribe_wrench(self) -> None:
        self._wrench_sub = self.create_subscription(
            WrenchStamped, protocol.WRENCH_TOPIC, self._on_wrench, self._wrench_qos, raw=True
        )

    def _take_wrench(self) -> bytes | None:
        if self._wrench_sub is None:
            return None
        # Without the handle's guard per call (twice a sample): the subscription lives as long as the node.
        taken = take_entered(self._wrench_sub.handle, WrenchStamped, True)
        return None if taken is None else bytes(taken[0])

    def _decode(self, data: bytes) -> tuple[int, float, tuple[float, float, float]] | None:
        """A wrench sample's stamp, axial force and force vector, or None (logged) if it is not one."""
        wrench = read_wrench(data, self._frame_id, self._ignored, self._wrench_reader)
        if wrench is None:
            return None
        return wrench.stamp_ns, project(self._force_axis, wrench.linear), wrench.linear

    def _on_wrench(self, data: bytes) -> None:
        # Behind (the process was descheduled): every waiting reading is safety-checked, but
        # only the newest is controlled - a command for an old sample would only come later.
        # A repeated or out-of-order sample behind a newer one is served after it, as bad input.
        sample = self._decode(data)
        behind: list[tuple[int, float, tuple[float, float, float]]] = []
        while (newer := self._take_wrench()) is not None:
            following = self._decode(newer)
            if following is None:
                continue
            if sample is not None and following[0] <= sample[0]:
                behind.append(following)
                continue
            if sample is not None:
                self._core.skip(sample[1])
                self._tell()
            sample = following
        if sample is not None:
            self._serve(*sample)
        for late in behind:
            self._serve(*late)

    def _serve(self, stamp: int, reading: float, force: tuple[float, float, float]) -> None:
        # Under sim time the stamps are that clock, and /clock (best effort) can lag the samples.
        sim_time = self._sim_time
        if sim_time and not self._outputs_matched:
            self._outputs_matched = True
            outputs = (self._arm.publisher, self._state_pub)
            if unmatched := wait_for_writers(self, outputs, OUTPUT_MATCH_TIMEOUT_S):
                self.get_logger().warn(
                    f'{", ".join(unmatched)} had not matched every subscription after '
                    f'{OUTPUT_MATCH_TIMEOUT_S:g} s: answering anyway, those readers may miss the first samples'
                )
        # Without sim time the node clock is the system clock: read it without rclpy's Time object
        # (a tenth of the cycle's Python under load).
        now = self.get_clock().now().nanoseconds if sim_time else time.time_ns()
        position = math.nan
        joints = None
        if self._joints is not None:
            measured = self._joints.for_sample(stamp, sim_time)
            if measured is None:
                return
            if self._description is None:
                position = float(measured[0])
            else:
                joints = measured
        if sim_time and self._core.config.use_topic:
            self._desired.wait_for(stamp, now)
        if sim_time and self._motion is not None:
            self._motion.wait_for(stamp)
        tracking = self._core.normal
        force_n = None if tracking is None else np.array(force)
        answer = self._core.sample(stamp, reading, now, sim_time, position, joints, force_n)
        self._tell()
        if answer is None:
            return
        self._arm.send(stamp, answer.command, answer.joints)
        if answer.state is not None:
            self._publish_state(self._state_wire.encode(stamp, answer.state))
        if tracking is not None and tracking.normal is not None:
            self._publish_normal(self._normal_wire.encode(stamp, tracking.normal))

    def _tell(self) -> None:
        """Log what the core noticed; a stop that latched is answered with zero at once."""
        for notice in self._core.notices:
            if notice.level == 'ignored':
                self._ignored.warn(notice.kind, notice.text)
            elif notice.level == 'stop':
                self.get_logger().error(notice.text)
                self._send_stop()
            elif notice.level == 'warn':
                self.get_logger().warn(notice.text)
            else:
                self.get_logger().info(notice.text)
        self._core.notices.clear()

    def _watch_sensor(self) -> None:
        now = self.get_clock().now().nanoseconds
        waiting = self._take_wrench()
        served = self._core.samples
        if waiting is not None:
            self._on_wrench(waiting)
        # Only a new sample is a live sensor: one repeating its last stamp, waiting at every
        # check on a loaded machine, must still latch the stale stop.
        if self._core.watch(now, self._core.samples > served):
            self._send_stop()
        self._tell()

    def _watch_commanders(self, matched: bool = False) -> None:
        """The graph's look for other commanders; ``matched``: the command watch has just seen
        another publisher match, which may have gone again (a one-shot publisher)."""
        topic = self._arm.publisher.topic_name
        others = other_commanders(self, topic)
        if not others and not matched:
            return
        said = (
            f'{describe(others)} also publishing on {topic}'
            if others
            else f'a publisher came and went on {topic}, gone from the graph before it could be named '
            '(a one-shot, as ros2 topic pub --once)'
        )
        if self._core.stop != StopReason.OTHER_COMMANDER:
            # At once, named or not: a fight on the arm does not wait for the graph's names.
            self._core.latch(StopReason.OTHER_COMMANDER, said)
            self._commanders_named = not unnamed(others)
            self._tell()
        elif matched or (not self._commanders_named and not unnamed(others)):
            self._commanders_named = not unnamed(others)
            self.get_logger().error(f'the other commander: {said}')

    def _send_stop(self, command: float | None = None, joints: np.ndarray | None = None) -> None:
        last = self._core.last_stamp_ns
        held = self._core.held_command if command is None else command
        if self._description is not None:
            joints = self._core.held_joints if joints is None else joints
            if joints is None:
                return  # no arm known yet: nothing was ever sent
        self._arm.send_stop(held, self.get_clock().now().nanoseconds if last is None else last, joints)

    def close(self) -> None:
        """Leave the arm safe before the node goes, however it ends (force_control.ros.loop.run_node):
        a ros2_control velocity controller keeps its last command, so the last one sent must be
        zero velocity, a zero twist or the measured joint position - and delivered, not queued."""
        joints = None
        if self._description is not None:
            heard = self._joints is not None and self._joints.stamp_ns is not None
            measured_joints = self._joints.positions if heard and self._joints is not None else None
            joints = self._core.exit_joints(measured_joints)
            command: float | None = 0.0 if joints is not None else None
            said = '' if joints is None else '[' + ', '.join(f'{value:.6g}' for value in joints) + ']'
        else:
            measured = float(self._joints.positions[0]) if self._joints is not None else math.nan
            command = self._core.exit_command(measured)
            said = '' if command is None else f'{command:.6g}'
        if command is None:
            self.get_logger().error(
                'exiting with no joint position ever measured (or no arm known): no command to hold, none sent'
            )
            return
        if not self.context.ok():
            self.get_logger().error('exiting after the ROS context shut down: the safe command could not be sent')
            return
        self._send_stop(command, joints)
        readers = self._arm.publisher.get_subscription_count() - 1  # not its own watch (CommandWatch)
        # Spent, the budget still keeps the writer a floor's time, for a reader the machine starves.
        now_s = time.monotonic()
        spent = EXIT_BUDGET.spent(now_s)
        allowance_s = EXIT_BUDGET.allowance_s(EXIT_ACK_TIMEOUT_S, now_s, LAST_SAMPLE_FLOOR_S)
        acked = self._arm.publisher.wait_for_all_acked(Duration(nanoseconds=round(allowance_s * 1e9)))
        unit = {'position': 'm', 'joint_positions': 'rad', 'joint_velocities': 'rad/s'}.get(self._interface, 'm/s')
        if acked:
            ack = ', acknowledged'
        elif spent:
            ack = (
                f'; its acknowledgement not awaited: {EXIT_BUDGET.spent_s(now_s):.2f} s into the exit, its '
                f'{EXIT_BUDGET.budget_s:g} s budget leaves only the {LAST_SAMPLE_FLOOR_S:g} s its writer is kept'
            )
        else:
            ack = f'; not yet acknowledged after {allowance_s:.2g} s (DDS acknowledges on its heartbeat)'
        self.get_logger().info(
            f'exiting: sent the safe command ({said} {unit}) on {self._arm.topic} to {readers} subscriber(s){ack}'
        )

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._joints is not None and self._joints.refusal:
            self._joints.retry()
            response.success, response.message = True, 'the loop waits for a joint state again'
            return response
        others = other_commanders(self, self._arm.publisher.topic_name)
        if others:
            response.success = False
            response.message = (
                f'not reset: {describe(others)} also publishing on {self._arm.publisher.topic_name}; stop it first'
            )
            return response
        response.success, response.message = self._core.reset(self.get_clock().now().nanoseconds)
        self._tell()
        return response

    def _on_tare(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._core.tare()
        self._tell()
        return response

    def _publish_diagnostics(self) -> None:
        status = self._core.status()
        values = dict(status.values)
        values['ignored_messages'] = self._ignored.count
        values['scheduling'] = self._scheduling
        level, message = LEVELS[status.level], status.message
        bound = self._core.law.resting_bound
        values['gamma_hat_at_bound'] = {-1: 'gamma_min', 0: 'none', 1: 'gamma_max'}[bound]
        motion = self._core.motion
        if motion is not None:
            values['targets_accepted'] = motion.accepted
            values['targets_refused'] = sum(motion.refused.values())
            for reason, count in sorted(motion.refused.items()):
                values[f'targets_refused_{reason}'] = count
            values['following_target'] = motion.current(self.get_clock().now().nanoseconds) is not None
        gate = self._core.contact_gate
        if gate is not None:
            values['motion_contact_losses'] = gate.losses
            values['motion_waiting_for_contact'] = gate.waiting
        if bound:
            resting = resting_bound_text(self._core.config, bound)
            now = self.get_clock().now().nanoseconds
            if self._bound_said_ns is None or now - self._bound_said_ns >= BOUND_LOG_PERIOD_NS:
                self.get_logger().warn(resting)
                self._bound_said_ns = now
            if level == DiagnosticStatus.OK:
                level, message = DiagnosticStatus.WARN, resting
        else:
            self._bound_said_ns = None  # a rest that begins again is said at once
        refusal = next((a.refusal for a in (self._description, self._joints) if a is not None and a.refusal), '')
        if refusal:
            level, message = DiagnosticStatus.ERROR, refusal
        self._diag_pub.publish(make_diagnostics(self, NODE_NAME, level, message, values))


USAGE = NodeUsage(
    executable=NODE_NAME,
    package='force_control',
    summary=(
        'The outer force loop (Roy & Whitcomb SPR, TTC, TTCA) around a position- or velocity-controlled\n'
        "arm: one law step per wrench sample, the command on the command_interface's topic.\n"
        'Services: ~/reset (clears a safe stop), ~/tare (zeroes the sensor bias out of contact).\n'
        'On exit (Ctrl-C, SIGTERM, an error) it sends the safe command first: zero velocity, a zero\n'
        'twist, or the measured joint position.'
    ),
    topics=(
        ('subscribes', protocol.WRENCH_TOPIC, 'geometry_msgs/WrenchStamped'),
        ('subscribes', protocol.JOINT_STATES_TOPIC, 'sensor_msgs/JointState (command_interface position, joint_*)'),
        ('subscribes', protocol.ROBOT_DESCRIPTION_TOPIC, 'std_msgs/String, transient local (joint_*)'),
        ('subscribes', protocol.DESIRED_WRENCH_TOPIC, 'geometry_msgs/WrenchStamped (reference.type topic)'),
        (
            'subscribes',
            protocol.TARGET_POSE_TOPIC,
            'geometry_msgs/PoseStamped of the sensor frame in arm.base_frame: where the tool goes off the '
            'force axis (joint_*)',
        ),
        (
            'subscribes',
            protocol.TARGET_TWIST_TOPIC,
            "geometry_msgs/TwistStamped: the target's velocity, fed forward (joint_*)",
        ),
        ('subscribes', 'its command topic (below)', 'never read: another publisher matching it latches stop 5'),
        ('publishes', protocol.COMMAND_TOPIC, 'std_msgs/Float64MultiArray (command_interface velocity)'),
        (
            'publishes',
            protocol.POSITION_COMMAND_TOPIC,
            'std_msgs/Float64MultiArray (command_interface position; joint_positions: every joint)',
        ),
        (
            'publishes',
            protocol.JOINT_VELOCITIES_COMMAND_TOPIC,
            'std_msgs/Float64MultiArray (command_interface joint_velocities: every joint)',
        ),
        ('publishes', protocol.TWIST_COMMAND_TOPIC, 'geometry_msgs/TwistStamped (command_interface twist)'),
        ('publishes', protocol.CONTROLLER_STATE_TOPIC, 'force_control_msgs/ControllerState'),
        ('publishes', protocol.DIAGNOSTICS_TOPIC, 'diagnostic_msgs/DiagnosticArray'),
    ),
    params_files=(
        'outer_force_controller.yaml',
        'arm_velocity.yaml',
        'arm_position.yaml',
        'arm_moveit_servo.yaml',
        'arm_twist.yaml',
        'arm_joint_positions.yaml',
        'arm_joint_velocities.yaml',
    ),
    example=f'{NODE_NAME} --ros-args --params-file outer_force_controller.yaml -p controller:=ttc',
)


def main(args: Sequence[str] | None = None) -> None:
    run_node(OuterForceController, USAGE, args)


if __name__ == '__main__':
    main()

"""The outer_force_controller parameter table: the one place each of its parameters is written.

One row per ROS parameter of the ``outer_force_controller`` node: its default, bounds,
documentation and the field of the core's ControllerConfig it fills (force_control.paramspec).
The node declares the rows, the offline simulator and the docs read them, and
force_control.config builds the configuration from them and adds the cross-parameter checks.
No number of the simulated stage is here: what the controller knows of a particular axis
(its servo, its environment's compliance) comes from that axis's params file.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from force_control.core.command import COMMAND_INTERFACES, unit_axis
from force_control.core.laws import CONTROLLERS
from force_control.core.reference import FEEDFORWARD_MODES, MAX_COMPONENTS, REFERENCE_TYPES
from force_control.paramspec import Fill, ParamSpec
from force_control.ros.scheduling import SCHEDULING_PARAMS

NODE_NAME = 'outer_force_controller'
# reference.type: the generator's trajectories, or the desired force from ~/desired_wrench.
TOPIC_REFERENCE = 'topic'


def _ns(seconds: float) -> int:
    return round(seconds * 1e9)


def _ms_ns(milliseconds: float) -> int:
    return round(milliseconds * 1e6)


def _unit(name: str) -> Callable[[list[float]], tuple[float, float, float]]:
    """The converter of a unit-vector row (refuses a non-unit one, naming the row)."""
    return lambda values: unit_axis(name, values)


CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'controller',
        str,
        'ttca',
        'force law: integral set-point regulator, trajectory tracking, or adaptive trajectory tracking',
        choices=CONTROLLERS,
        fills=('law.controller',),
    ),
    ParamSpec('k_f', float, 0.5, 'force feedback gain', 'm/(N s)', 1e-9, 100.0, fills=('law.k_f',)),
    ParamSpec('alpha', float, 1.0, 'adaptation gain of TTCA', 'm/N^3', 0.0, 1e6, fills=('law.alpha',)),
    # The environment's compliance is a property of the site, not of the controller: none is
    # assumed (TTC feeds nothing forward, TTCA starts from the stiffest estimate, the least
    # feed-forward), and an axis's params file says what it knows (config/jhu_stage.yaml).
    # The stiffest surface TTCA admits, gamma_min, is bounded by the gain: the sampled loop's
    # k_f T / gamma_min must stay below 2 (force_control.config.check_loop_gain). The defaults are
    # the paper's stage (k_f 0.5 at 1 kHz): 1e-3 m/N keeps every k_f up to 1 from ringing there;
    # an arm's params file lowers gamma_min and k_f together (config/arm_joint_positions.yaml).
    ParamSpec(
        'gamma',
        float,
        0.0,
        "known environment compliance 1/k (TTC; on an arm, in series with the arm's own); 0: none known, so "
        'TTC feeds nothing forward (warned); given, k_f is checked against it (loop gain k_f T / gamma below 2)',
        'm/N',
        0.0,
        1e3,
        fills=('law.gamma',),
    ),
    ParamSpec(
        'gamma_hat_initial',
        float,
        1e-3,
        'initial compliance estimate (TTCA), in [gamma_min, gamma_max]',
        'm/N',
        0.0,
        1e3,
        fills=('law.gamma_hat_initial',),
    ),
    ParamSpec(
        'gamma_min',
        float,
        1e-3,
        'lower projection bound of the estimate: the stiffest surface TTCA admits (with k_f and '
        'sample_rate_hz: a loop gain k_f T / gamma_min of 2 or more is refused, above 1 warned)',
        'm/N',
        0.0,
        1e3,
        fills=('law.gamma_min',),
    ),
    ParamSpec(
        'gamma_max', float, 1.0, 'upper projection bound of the estimate', 'm/N', 0.0, 1e3, fills=('law.gamma_max',)
    ),
    ParamSpec(
        'contact_threshold_n',
        float,
        0.02,
        'contact is made above this force',
        'N',
        0.0,
        1e3,
        fills=('law.contact_threshold_n',),
    ),
    ParamSpec(
        'contact_hysteresis_n',
        float,
        0.01,
        'contact is lost below threshold minus this',
        'N',
        0.0,
        1e3,
        fills=('law.contact_hysteresis_n',),
    ),
    ParamSpec(
        'excitation_threshold_n_per_s',
        float,
        1e-3,
        'adaptation freezes while |fd_dot| is below this',
        'N/s',
        0.0,
        1e6,
        fills=('law.excitation_threshold_n_per_s',),
    ),
    ParamSpec(
        'blend_time_s',
        float,
        0.05,
        'time over which the feed-forward blends in or out (contact, switches)',
        's',
        0.0,
        10.0,
        fills=('law.blend_time_s',),
    ),
    ParamSpec(
        'velocity_limit_m_per_s',
        float,
        0.5,
        'velocity command clamp (freezes adaptation while active)',
        'm/s',
        1e-9,
        100.0,
        read_only=True,
        fills=('law.velocity_limit_m_per_s',),
    ),
    ParamSpec(
        'force_limit_n',
        float,
        1.5,
        'over-force: a reading with |f| above this latches the safe stop',
        'N',
        1e-6,
        1e5,
        read_only=True,
        fills=('limits.force_limit_n',),
    ),
    ParamSpec(
        'sensor_range_n',
        float,
        2.0,
        "the sensor's full scale: a reading at it is over-range and latches the safe stop "
        "(the default is low on purpose: set your sensor's, or an arm stops at its first firm contact)",
        'N',
        1e-6,
        1e5,
        read_only=True,
        fills=('limits.sensor_range_n',),
    ),
    ParamSpec(
        'sensor_timeout_ms',
        float,
        20.0,
        'stale force: no sample for this long latches the safe stop (node clock: sim time under use_sim_time)',
        'ms',
        0.1,
        1e5,
        read_only=True,
        fills=(Fill('limits.sensor_timeout_ns', _ms_ns), Fill('law.adapt_max_interval_s', lambda ms: ms / 1000.0)),
    ),
    ParamSpec(
        'stale_resume_ms',
        float,
        0.0,
        'ride-through: a stale stop whose samples come back within this long of the last one holds the arm '
        'meanwhile and then resumes by itself (the reference where it stopped, the feed-forward blended in); '
        'a longer gap latches until ~/reset. 0: every stale stop latches (node clock)',
        'ms',
        0.0,
        1e5,
        read_only=True,
        fills=(Fill('limits.stale_resume_ns', _ms_ns),),
    ),
    ParamSpec(
        'retract_speed_m_per_s',
        float,
        0.005,
        'recovery: after ~/reset from an over-force or '
        'over-range stop with the force still over the limit, the axis moves away from the surface '
        'at this speed until the force is inside the limits, then control resumes',
        'm/s',
        1e-9,
        100.0,
        read_only=True,
        fills=('limits.retract_speed_m_per_s',),
    ),
    ParamSpec(
        'retract_timeout_s',
        float,
        10.0,
        'recovery: still over the limit after retracting this long, the stop latches again',
        's',
        1e-3,
        1e4,
        read_only=True,
        fills=(Fill('limits.retract_timeout_ns', _ns),),
    ),
    ParamSpec(
        'sensor_frame_id',
        str,
        'ft_sensor',
        'frame_id the wrench must carry (the force '
        "sensor's frame); a wrench in another frame is ignored. Empty: any frame",
        read_only=True,
    ),
    ParamSpec(
        'force_axis',
        list,
        [0.0, 0.0, 1.0],
        "unit vector in the sensor frame: the contact force is the wrench's force projected on it "
        '(choose its sign so that pressing harder reads larger)',
        '1',
        read_only=True,
        fills=(Fill('force_axis', _unit('force_axis')),),
    ),
    ParamSpec(
        'command_interface',
        str,
        'velocity',
        'what the arm takes: velocity (Float64MultiArray, one joint, m/s, on velocity_controller/commands), '
        'position (Float64MultiArray, one joint, m, on forward_position_controller/commands), twist '
        '(TwistStamped along twist.axis in twist.frame_id, on servo_node/delta_twist_cmds), or every joint '
        "of the URDF's chain from arm.base_frame to sensor_frame_id: joint_positions (rad, on "
        'forward_position_controller/commands) or joint_velocities (rad/s, on forward_velocity_controller/commands)',
        choices=COMMAND_INTERFACES,
        read_only=True,
        fills=('command.interface',),
    ),
    ParamSpec(
        'press_direction',
        int,
        1,
        'the sign (1 or -1) of the joint, twist-axis or (joint interfaces) force-axis motion that increases '
        'the contact force',
        '',
        -1,
        1,
        read_only=True,
        fills=('command.press_direction',),
    ),
    ParamSpec(
        'position.joint_name',
        str,
        'axis',
        'position interface: the joint in /joint_states whose measured position the reference starts from',
        read_only=True,
    ),
    ParamSpec(
        'position.max_lead_m',
        float,
        0.002,
        'position interface: the reference never leads the measured position by more than this '
        "(pulled back, adaptation frozen, counted); joint_positions: the same bound on the tool's motion",
        'm',
        1e-9,
        10.0,
        read_only=True,
        fills=('command.max_lead_m',),
    ),
    ParamSpec(
        'position.joint_state_timeout_s',
        float,
        2.0,
        'position and joint interfaces: with no joint state for their joints this long after the first '
        'wrench, the loop refuses to start',
        's',
        1e-3,
        1e4,
        read_only=True,
    ),
    ParamSpec(
        'arm.robot_description_file',
        str,
        '',
        "joint interfaces: the URDF file of the arm; empty: the robot_state_publisher's /robot_description topic",
        read_only=True,
    ),
    ParamSpec(
        'arm.robot_description_timeout_s',
        float,
        5.0,
        'joint interfaces: with no /robot_description this long after start, the loop refuses to start',
        's',
        1e-3,
        1e4,
        read_only=True,
    ),
    ParamSpec(
        'arm.base_frame',
        str,
        'base_link',
        "joint interfaces: the URDF frame of the arm's fixed base, where its chain to sensor_frame_id starts",
        read_only=True,
        fills=('arm.base_frame',),
    ),
    ParamSpec(
        'arm.hold_gain_per_s',
        float,
        2.0,
        "joint interfaces: the gain returning the tool's five other pose components to the start pose",
        '1/s',
        0.0,
        100.0,
        read_only=True,
        fills=('arm.hold_gain_per_s',),
    ),
    ParamSpec(
        'motion.gain_per_s',
        float,
        10.0,
        "joint interfaces: the gain closing the tool's five other pose components on the target "
        'streamed on ~/target_pose (its ~/target_twist fed forward)',
        '1/s',
        0.0,
        100.0,
        read_only=True,
        fills=('arm.motion_gain_per_s',),
    ),
    ParamSpec(
        'motion.target_timeout_ms',
        float,
        200.0,
        'joint interfaces: a target pose (or twist) older than this is none: the tool holds where it is '
        'and force control goes on',
        'ms',
        1.0,
        1e5,
        read_only=True,
        fills=(Fill('arm.target_timeout_ns', lambda ms: round(ms * 1e6)),),
    ),
    ParamSpec(
        'motion.max_deviation_m',
        float,
        0.01,
        'joint interfaces: the tool farther than this from its target off the force axis latches a '
        'safe stop (stop 8), naming the distance (0: no limit)',
        'm',
        0.0,
        1.0,
        read_only=True,
        fills=('arm.max_deviation_m',),
    ),
    ParamSpec(
        'motion.max_speed_m_per_s',
        float,
        0.1,
        "joint interfaces: the tool's speed off the force axis, at most (closing on a target, fed "
        'forward, or holding); a ~/target_twist faster than it is refused',
        'm/s',
        1e-4,
        2.0,
        read_only=True,
        fills=('arm.max_speed_m_per_s',),
    ),
    ParamSpec(
        'motion.contact_lost_ms',
        float,
        50.0,
        'joint interfaces: the target is followed only in contact; out of contact this long while '
        'moving (below contact_threshold_n less its hysteresis), the motion holds where the tool is '
        'while the law approaches again, and goes on in contact (0: never waits for contact)',
        'ms',
        0.0,
        1e4,
        read_only=True,
        fills=(Fill('arm.contact_lost_ns', lambda ms: round(ms * 1e6)),),
    ),
    ParamSpec(
        'arm.damping_m',
        float,
        0.01,
        'joint interfaces: lambda of the damped least-squares inverse of the Jacobian',
        'm',
        0.0,
        1.0,
        read_only=True,
        fills=('arm.damping_m',),
    ),
    ParamSpec(
        'arm.min_manipulability',
        float,
        0.01,
        'joint interfaces: a pose whose sqrt(det(J J^T)) is below this is near a singularity: safe stop',
        '',
        0.0,
        1e3,
        read_only=True,
        fills=('arm.min_manipulability',),
    ),
    ParamSpec(
        'arm.joint_limit_margin_rad',
        float,
        0.02,
        'joint interfaces: a joint this close to a position limit of the URDF is at it: safe stop',
        'rad',
        0.0,
        1.0,
        read_only=True,
        fills=('arm.joint_limit_margin_rad',),
    ),
    ParamSpec(
        'normal.tracking',
        bool,
        False,
        "joint interfaces: the force axis follows the surface's normal, estimated online from the "
        'measured force less the friction along the motion (force_control.core.normal); false: '
        'the force_axis, fixed in the sensor frame',
        read_only=True,
        fills=('normal.tracking',),
    ),
    ParamSpec(
        'normal.time_constant_s',
        float,
        0.2,
        "normal.tracking: the measured normal's first-order filter",
        's',
        1e-3,
        100.0,
        read_only=True,
        fills=('normal.time_constant_s',),
    ),
    ParamSpec(
        'normal.max_rate_deg_per_s',
        float,
        30.0,
        'normal.tracking: the estimate turns at most this fast',
        'deg/s',
        0.01,
        1000.0,
        read_only=True,
        fills=(Fill('normal.max_rate_rad_per_s', math.radians),),
    ),
    ParamSpec(
        'normal.min_speed_m_per_s',
        float,
        0.002,
        'normal.tracking: the estimate learns only while the tool slides faster than this (at rest the '
        "static friction's direction is unknown)",
        'm/s',
        1e-5,
        1.0,
        read_only=True,
        fills=('normal.min_speed_m_per_s',),
    ),
    ParamSpec(
        'twist.frame_id',
        str,
        'ft_sensor',
        "twist interface: the twist's frame_id (MoveIt Servo: a frame it knows, e.g. the end effector's)",
        read_only=True,
        fills=('command.twist_frame_id',),
    ),
    ParamSpec(
        'twist.axis',
        list,
        [0.0, 0.0, 1.0],
        'twist interface: unit vector in twist.frame_id along which the linear velocity is sent',
        '1',
        read_only=True,
        fills=(Fill('command.twist_axis', _unit('twist.axis')),),
    ),
    ParamSpec(
        'twist.follow_targets',
        bool,
        False,
        "twist interface: send the whole twist of sensor_frame_id - the law's velocity along the force axis "
        'and the other five components after ~/target_pose, as the joint interfaces do, from the URDF '
        '(arm.robot_description_file or /robot_description) and /joint_states; twist.frame_id is then '
        "arm.base_frame or sensor_frame_id (MoveIt Servo with its robot); false: the law's velocity along "
        'twist.axis only',
        read_only=True,
        fills=('command.twist_follows',),
    ),
    ParamSpec(
        'sample_rate_hz',
        float,
        1000.0,
        "nominal force sample rate: the feed-forward horizon and the first sample's period",
        'Hz',
        1.0,
        1e5,
        read_only=True,
        fills=(Fill('period_s', lambda hz: 1.0 / hz),),
    ),
    ParamSpec(
        'tare_samples',
        int,
        100,
        'readings averaged by ~/tare',
        '',
        1,
        100000,
        read_only=True,
        fills=('limits.tare_samples', 'normal.tare_samples'),
    ),
    # What the controller is told of the inner loop it drives: nothing by default (an arm's own),
    # so no check; the stage's params file (config/jhu_stage.yaml) says what the simulated one is.
    ParamSpec(
        'servo.inner_loop',
        str,
        'unknown',
        'the inner velocity loop this controller drives (pi: k_f is checked against its stability limit, '
        'from servo.mass_kg, servo.k_v_ns_per_m, servo.k_i_n_per_m and k = 1/gamma; unknown: no check)',
        choices=('p', 'pi', 'exact', 'unknown'),
        read_only=True,
    ),
    ParamSpec(
        'servo.mass_kg',
        float,
        0.0,
        'moving mass of the servoed axis (PI check; 0: not given)',
        'kg',
        0.0,
        1e6,
        read_only=True,
    ),
    ParamSpec(
        'servo.k_v_ns_per_m',
        float,
        0.0,
        'velocity loop gain (PI check; 0: not given)',
        'N s/m',
        0.0,
        1e9,
        read_only=True,
    ),
    ParamSpec(
        'servo.k_i_n_per_m', float, 0.0, 'velocity loop integral gain (PI check)', 'N/m', 0.0, 1e12, read_only=True
    ),
    ParamSpec(
        'servo.backdrivable', bool, True, 'whether the contact force acts on the axis (PI check)', read_only=True
    ),
    ParamSpec(
        'feedforward',
        str,
        'secant',
        'fd_dot fed forward: mean slope over the hold interval, or the analytic derivative',
        choices=FEEDFORWARD_MODES,
        fills=('feedforward',),
    ),
    ParamSpec(
        'reference.type',
        str,
        'sine',
        'desired force trajectory, or topic: the force of ~/desired_wrench (WrenchStamped in sensor_frame_id, '
        'projected on force_axis)',
        choices=(*REFERENCE_TYPES, TOPIC_REFERENCE),
        fills=(
            Fill('reference.type', lambda kind: 'constant' if kind == TOPIC_REFERENCE else kind),
            Fill('use_topic', lambda kind: kind == TOPIC_REFERENCE),
        ),
    ),
    # Five periods of a 10 Hz task node, the slowest a task node should publish at
    # (doc/running.md): one lost or late message is not a stale feed, a task node that died is
    # one within half a second.
    ParamSpec(
        'reference.topic_timeout_s',
        float,
        0.5,
        'topic: with no ~/desired_wrench this long the reference is stale: its last value is held with fd_dot = 0',
        's',
        1e-3,
        1e4,
        read_only=True,
        fills=(Fill('topic.timeout_ns', _ns),),
    ),
    ParamSpec(
        'reference.rate_time_constant_s',
        float,
        0.02,
        "topic: time constant of the first-order filter on the messages' difference quotient, which is fd_dot",
        's',
        0.0,
        10.0,
        read_only=True,
        fills=('topic.rate_time_constant_s',),
    ),
    ParamSpec(
        'reference.offset_n',
        float,
        0.3,
        'force before the start, and the mean',
        'N',
        -1e4,
        1e4,
        fills=('reference.offset_n', 'topic.initial_n'),
    ),
    ParamSpec(
        'reference.amplitude_n',
        float,
        0.2,
        'amplitude (sine/chirp), bound of the sum (multisine) or size (step, ramp, min_jerk)',
        'N',
        -1e4,
        1e4,
        fills=('reference.amplitude_n',),
    ),
    ParamSpec(
        'reference.frequency_hz',
        float,
        0.5,
        'frequency (sine), start frequency (chirp), lowest frequency (multisine)',
        'Hz',
        0.0,
        500.0,
        fills=('reference.frequency_hz',),
    ),
    ParamSpec(
        'reference.frequency_end_hz',
        float,
        3.0,
        'end frequency (chirp), highest frequency (multisine)',
        'Hz',
        0.0,
        500.0,
        fills=('reference.frequency_end_hz',),
    ),
    ParamSpec(
        'reference.start_time_s',
        float,
        0.0,
        'time the trajectory starts',
        's',
        0.0,
        1e7,
        fills=('reference.start_time_s',),
    ),
    ParamSpec(
        'reference.duration_s',
        float,
        1.0,
        'duration of ramp, min_jerk and chirp',
        's',
        1e-6,
        1e7,
        fills=('reference.duration_s',),
    ),
    ParamSpec(
        'reference.components',
        int,
        5,
        'number of sines (multisine): frequencies '
        'log-spaced from frequency_hz to frequency_end_hz, each of amplitude_n / components',
        '',
        1,
        MAX_COMPONENTS,
        fills=('reference.components',),
    ),
    ParamSpec(
        'reference.seed',
        int,
        0,
        "seed of the multisine's phases (uniform in [0, 2 pi))",
        '',
        0,
        2**63 - 1,
        fills=('reference.seed',),
    ),
    *SCHEDULING_PARAMS,
)

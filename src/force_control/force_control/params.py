"""The outer_force_controller parameter table.

One row per ROS parameter of the ``outer_force_controller`` node, each default read from the
core's frozen parameters; the offline simulator reads the same table, so a params file means
the same thing to both. force_control.config turns a set of values into the core's
ControllerConfig.
"""

from __future__ import annotations

from force_control.core.command import COMMAND_INTERFACES, CommandParams
from force_control.core.controller import ControllerConfig
from force_control.core.laws import CONTROLLERS, LawParams
from force_control.core.reference import FEEDFORWARD_MODES, MAX_COMPONENTS, REFERENCE_TYPES, ReferenceParams
from force_control.core.safety import SafetyLimits
from force_control.core.topic_reference import TopicReferenceParams
from force_control.paramspec import ParamSpec
from force_control.ros.scheduling import SCHEDULING_PARAMS

NODE_NAME = 'outer_force_controller'

# Every default is defined once, in the core's frozen parameters; the table reads them.
LAW = LawParams()
REFERENCE = ReferenceParams()
LIMITS = SafetyLimits()
COMMAND = CommandParams()
CONTROLLER = ControllerConfig(LAW, REFERENCE)
TOPIC = TopicReferenceParams()
# reference.type: the generator's trajectories, or the desired force from ~/desired_wrench.
TOPIC_REFERENCE = 'topic'

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'controller',
        str,
        LAW.controller,
        'force law: integral set-point regulator, trajectory tracking, or adaptive trajectory tracking',
        choices=CONTROLLERS,
    ),
    ParamSpec('k_f', float, LAW.k_f, 'force feedback gain', 'm/(N s)', 1e-9, 100.0),
    ParamSpec('alpha', float, LAW.alpha, 'adaptation gain of TTCA', 'm/N^3', 0.0, 1e6),
    ParamSpec('gamma', float, LAW.gamma, 'known environment compliance 1/k (TTC)', 'm/N', 0.0, 1e3),
    ParamSpec('gamma_hat_initial', float, LAW.gamma_hat_initial, 'initial compliance estimate (TTCA)', 'm/N', 0.0, 1e3),
    ParamSpec('gamma_min', float, LAW.gamma_min, 'lower projection bound of the estimate', 'm/N', 0.0, 1e3),
    ParamSpec('gamma_max', float, LAW.gamma_max, 'upper projection bound of the estimate', 'm/N', 0.0, 1e3),
    ParamSpec('contact_threshold_n', float, LAW.contact_threshold_n, 'contact is made above this force', 'N', 0.0, 1e3),
    ParamSpec(
        'contact_hysteresis_n',
        float,
        LAW.contact_hysteresis_n,
        'contact is lost below threshold minus this',
        'N',
        0.0,
        1e3,
    ),
    ParamSpec(
        'excitation_threshold_n_per_s',
        float,
        LAW.excitation_threshold_n_per_s,
        'adaptation freezes while |fd_dot| is below this',
        'N/s',
        0.0,
        1e6,
    ),
    ParamSpec(
        'blend_time_s',
        float,
        LAW.blend_time_s,
        'time over which the feed-forward blends in or out (contact, switches)',
        's',
        0.0,
        10.0,
    ),
    ParamSpec(
        'velocity_limit_m_per_s',
        float,
        LAW.velocity_limit_m_per_s,
        'velocity command clamp (freezes adaptation while active)',
        'm/s',
        1e-9,
        100.0,
        read_only=True,
    ),
    ParamSpec(
        'force_limit_n',
        float,
        LIMITS.force_limit_n,
        'over-force: a reading with |f| above this latches the safe stop',
        'N',
        1e-6,
        1e5,
        read_only=True,
    ),
    ParamSpec(
        'sensor_range_n',
        float,
        LIMITS.sensor_range_n,
        "the sensor's full scale: a reading at it is over-range and latches the safe stop",
        'N',
        1e-6,
        1e5,
        read_only=True,
    ),
    ParamSpec(
        'sensor_timeout_ms',
        float,
        LIMITS.sensor_timeout_ns / 1e6,
        'stale force: no sample for this long latches the safe stop (node clock: sim time under use_sim_time)',
        'ms',
        0.1,
        1e5,
        read_only=True,
    ),
    ParamSpec(
        'retract_speed_m_per_s',
        float,
        LIMITS.retract_speed_m_per_s,
        'recovery: after ~/reset from an over-force or '
        'over-range stop with the force still over the limit, the axis moves away from the surface '
        'at this speed until the force is inside the limits, then control resumes',
        'm/s',
        1e-9,
        100.0,
        read_only=True,
    ),
    ParamSpec(
        'retract_timeout_s',
        float,
        LIMITS.retract_timeout_ns / 1e9,
        'recovery: still over the limit after retracting this long, the stop latches again',
        's',
        1e-3,
        1e4,
        read_only=True,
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
    ),
    ParamSpec(
        'command_interface',
        str,
        COMMAND.interface,
        'what the arm takes: velocity (Float64MultiArray, one joint, m/s, on velocity_controller/commands), '
        'position (Float64MultiArray, one joint, m, on forward_position_controller/commands) or twist '
        '(TwistStamped along twist.axis in twist.frame_id, on servo_node/delta_twist_cmds)',
        choices=COMMAND_INTERFACES,
        read_only=True,
    ),
    ParamSpec(
        'press_direction',
        int,
        COMMAND.press_direction,
        'the sign (1 or -1) of the joint or twist-axis motion that increases the contact force',
        '',
        -1,
        1,
        read_only=True,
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
        COMMAND.max_lead_m,
        'position interface: the reference never leads the measured position by more than this '
        '(pulled back, adaptation frozen, counted)',
        'm',
        1e-9,
        10.0,
        read_only=True,
    ),
    ParamSpec(
        'position.joint_state_timeout_s',
        float,
        2.0,
        'position interface: with no joint state for position.joint_name this long after the first wrench, '
        'the loop refuses to start',
        's',
        1e-3,
        1e4,
        read_only=True,
    ),
    ParamSpec(
        'twist.frame_id',
        str,
        COMMAND.twist_frame_id,
        "twist interface: the twist's frame_id (MoveIt Servo: a frame it knows, e.g. the end effector's)",
        read_only=True,
    ),
    ParamSpec(
        'twist.axis',
        list,
        list(COMMAND.twist_axis),
        'twist interface: unit vector in twist.frame_id along which the linear velocity is sent',
        '1',
        read_only=True,
    ),
    ParamSpec(
        'sample_rate_hz',
        float,
        1.0 / CONTROLLER.period_s,
        "nominal force sample rate: the feed-forward horizon and the first sample's period",
        'Hz',
        1.0,
        1e5,
        read_only=True,
    ),
    ParamSpec('tare_samples', int, LIMITS.tare_samples, 'readings averaged by ~/tare', '', 1, 100000, read_only=True),
    # What the controller is told of the inner loop it drives: nothing by default (an arm's own),
    # so no check; the stage's params file (config/jhu_stage.yaml) says what the simulated one is.
    ParamSpec(
        'servo.inner_loop',
        str,
        'unknown',
        'the inner velocity loop this controller drives (pi: k_f is checked against its stability limit, '
        'from servo.mass_kg, servo.k_v_ns_per_m and servo.k_i_n_per_m; unknown: no check)',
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
        CONTROLLER.feedforward,
        'fd_dot fed forward: mean slope over the hold interval, or the analytic derivative',
        choices=FEEDFORWARD_MODES,
    ),
    ParamSpec(
        'reference.type',
        str,
        REFERENCE.type,
        'desired force trajectory, or topic: the force of ~/desired_wrench (WrenchStamped in sensor_frame_id, '
        'projected on force_axis)',
        choices=(*REFERENCE_TYPES, TOPIC_REFERENCE),
    ),
    ParamSpec(
        'reference.topic_timeout_s',
        float,
        TOPIC.timeout_ns / 1e9,
        'topic: with no ~/desired_wrench this long the reference is stale: its last value is held with fd_dot = 0',
        's',
        1e-3,
        1e4,
        read_only=True,
    ),
    ParamSpec(
        'reference.rate_time_constant_s',
        float,
        TOPIC.rate_time_constant_s,
        "topic: time constant of the first-order filter on the messages' difference quotient, which is fd_dot",
        's',
        0.0,
        10.0,
        read_only=True,
    ),
    ParamSpec('reference.offset_n', float, REFERENCE.offset_n, 'force before the start, and the mean', 'N', -1e4, 1e4),
    ParamSpec(
        'reference.amplitude_n',
        float,
        REFERENCE.amplitude_n,
        'amplitude (sine/chirp), bound of the sum (multisine) or size (step, ramp, min_jerk)',
        'N',
        -1e4,
        1e4,
    ),
    ParamSpec(
        'reference.frequency_hz',
        float,
        REFERENCE.frequency_hz,
        'frequency (sine), start frequency (chirp), lowest frequency (multisine)',
        'Hz',
        0.0,
        500.0,
    ),
    ParamSpec(
        'reference.frequency_end_hz',
        float,
        REFERENCE.frequency_end_hz,
        'end frequency (chirp), highest frequency (multisine)',
        'Hz',
        0.0,
        500.0,
    ),
    ParamSpec('reference.start_time_s', float, REFERENCE.start_time_s, 'time the trajectory starts', 's', 0.0, 1e7),
    ParamSpec(
        'reference.duration_s', float, REFERENCE.duration_s, 'duration of ramp, min_jerk and chirp', 's', 1e-6, 1e7
    ),
    ParamSpec(
        'reference.components',
        int,
        REFERENCE.components,
        'number of sines (multisine): frequencies '
        'log-spaced from frequency_hz to frequency_end_hz, each of amplitude_n / components',
        '',
        1,
        MAX_COMPONENTS,
    ),
    ParamSpec(
        'reference.seed', int, REFERENCE.seed, "seed of the multisine's phases (uniform in [0, 2 pi))", '', 0, 2**63 - 1
    ),
    *SCHEDULING_PARAMS,
)

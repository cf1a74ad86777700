"""The sim_arm parameter table: one row per ROS parameter of the ``sim_arm`` node, and the
ArmConfig the rows build (force_control.paramspec.Table).

Each row holds its default, bounds and unit and the field it fills; the dataclasses
(sim_stage.arm.model.ArmModelParams, sim_stage.arm.arm.ArmConfig) have none. The sensor is a
6-axis cell of +-200 N and +-10 N m; every row but ``paused`` and ``hold_at_s`` is read-only
(the model is compiled once, at start).
"""

from __future__ import annotations

from pathlib import Path

from force_control.core.command import unit_axis
from force_control.errors import ParamsError
from force_control.paramspec import Fill, ParamSpec, Table, Values
from force_control.ros.scheduling import SCHEDULING_PARAMS
from sim_stage.arm.arm import INTERFACES, ArmConfig
from sim_stage.arm.description import BASE_LINK, FLANGE
from sim_stage.arm.model import HOME_RAD, PLATE_SHAPES
from sim_stage.config_dir import default_config_dir
from sim_stage.models.sensor import MAX_LATENCY_SAMPLES, lowpass_samples
from sim_stage.params import MODES, check_holds

NODE_NAME = 'sim_arm'
URDF_FILE = 'sim_arm.urdf'


def read_urdf(path: str) -> str:
    """The URDF text of ``path`` ('' : the package's config/sim_arm.urdf), or ParamsError naming it."""
    file = Path(path) if path else default_config_dir() / URDF_FILE
    try:
        return file.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as exc:
        msg = f'robot_description_file = {str(file)!r} cannot be read ({exc}); accepted: a URDF file'
        raise ParamsError(msg) from None


def _triple(values: list[float]) -> tuple[float, float, float]:
    if len(values) != 3:
        msg = f'{values!r} is not a 3-vector; accepted: [x, y, z]'
        raise ParamsError(msg)
    return (values[0], values[1], values[2])


def _sensor_rows(prefix: str, field: str, unit: str, noise: float, rng: float, seed: int) -> tuple[ParamSpec, ...]:
    return (
        ParamSpec(
            f'{prefix}.noise_std',
            float,
            noise,
            'noise standard deviation',
            unit,
            0.0,
            100.0,
            read_only=True,
            fills=(f'{field}.noise_std_n',),
        ),
        ParamSpec(
            f'{prefix}.bias',
            float,
            0.0,
            'bias of each component (tare it out)',
            unit,
            -1e3,
            1e3,
            read_only=True,
            fills=(f'{field}.bias_n',),
        ),
        ParamSpec(
            f'{prefix}.range',
            float,
            rng,
            'full scale of each component, +-',
            unit,
            1e-6,
            1e5,
            read_only=True,
            fills=(f'{field}.range_n',),
        ),
        ParamSpec(
            f'{prefix}.bits',
            int,
            16,
            'converter resolution over the range (0: none)',
            'bit',
            0,
            32,
            read_only=True,
            fills=(f'{field}.bits',),
        ),
        ParamSpec(
            f'{prefix}.latency_samples',
            int,
            0,
            'samples between the wrench and its reading',
            '',
            0,
            MAX_LATENCY_SAMPLES,
            read_only=True,
            fills=(f'{field}.latency_samples',),
        ),
        ParamSpec(
            f'{prefix}.lowpass_hz',
            float,
            0.0,
            "cut-off of the cell's first-order low-pass (0: none)",
            'Hz',
            0.0,
            1e5,
            read_only=True,
            fills=(Fill(f'{field}.lowpass_samples', lowpass_samples, uses=('rate_hz',)),),
        ),
        ParamSpec(
            f'{prefix}.seed',
            int,
            seed,
            'seed of the noise stream',
            '',
            0,
            2**63 - 1,
            read_only=True,
            fills=(f'{field}.seed',),
        ),
    )


ARM_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'mode',
        str,
        'realtime',
        'realtime: paced by the wall clock; lockstep: publishes /clock and steps '
        'only when the command for the last sample has arrived',
        choices=MODES,
        read_only=True,
    ),
    ParamSpec(
        'rate_hz',
        float,
        500.0,
        'servo and sample rate (a UR e-series driver: 500 Hz)',
        'Hz',
        100.0,
        1000.0,
        read_only=True,
        fills=('rate_hz',),
    ),
    ParamSpec(
        'robot_description_file',
        str,
        '',
        "the arm's URDF ('': the package's config/sim_arm.urdf), published on /robot_description and loaded by MuJoCo",
        read_only=True,
        fills=(Fill('urdf', read_urdf),),
    ),
    ParamSpec(
        'servo_interface',
        str,
        'joint_positions',
        'what the arm takes: joint_positions (Float64MultiArray, '
        'rad, on forward_position_controller/commands), joint_velocities (rad/s, on '
        'forward_velocity_controller/commands) or twist (TwistStamped of tool0 in base_link or tool0, on '
        'servo_node/delta_twist_cmds)',
        choices=INTERFACES,
        read_only=True,
        fills=('interface',),
    ),
    ParamSpec(
        'twist.damping',
        float,
        0.05,
        "twist: the damped least squares' lambda (the simulation's stand-in for MoveIt Servo)",
        '',
        1e-6,
        1.0,
        read_only=True,
        fills=('twist_damping',),
    ),
    ParamSpec(
        'extrapolate_ticks',
        int,
        5,
        'real time, joint_positions: a tick whose command is late continues the commanded path, the '
        "newest set-point plus a step for each tick it is behind (UR's driver extrapolates a missing "
        'set-point), up to this many ticks behind; further, the newest is held (0: at once, as a bare '
        'forward position controller)',
        'tick',
        0,
        1000,
        read_only=True,
        fills=('extrapolate_ticks',),
    ),
    ParamSpec('frame_id', str, FLANGE, 'frame of the published wrench (the flange)', read_only=True),
    ParamSpec('base_frame', str, BASE_LINK, 'the base frame: a twist in it is taken as given', read_only=True),
    ParamSpec(
        'publish_ground_truth',
        bool,
        True,
        "publish each sample's ground truth on ~/ground_truth (force_control_msgs/ArmTruth), while "
        'something subscribes to it',
        read_only=True,
    ),
    ParamSpec(
        'command_timeout_ms',
        float,
        50.0,
        'real time: with no command for this long the arm holds its set-point',
        'ms',
        1.0,
        1e5,
        read_only=True,
    ),
    ParamSpec(
        'lockstep_timeout_s',
        float,
        2.0,
        'lockstep: report a stalled controller after waiting this long',
        's',
        0.01,
        1e4,
        read_only=True,
    ),
    ParamSpec(
        'wait_for_controller_s',
        float,
        0.0,
        'lockstep: at start (and released from pause with none), wait this long for a controller '
        'before free-running with held commands',
        's',
        0.0,
        1e4,
        read_only=True,
    ),
    ParamSpec('paused', bool, False, 'lockstep: hold before publishing the next sample while true'),
    ParamSpec(
        'hold_at_s', float, 0.0, 'lockstep: hold before publishing the sample at this time (0: never)', 's', 0.0, 1e9
    ),
    ParamSpec(
        'home_rad',
        list,
        list(HOME_RAD),
        'the joints at the start (rad, URDF order; the tool down)',
        'rad',
        read_only=True,
        fills=(Fill('model.home_rad', tuple),),
    ),
    ParamSpec(
        'servo.bandwidth_hz',
        float,
        20.0,
        "each joint servo's bandwidth at the home pose",
        'Hz',
        0.1,
        200.0,
        read_only=True,
        fills=('model.servo_bandwidth_hz',),
    ),
    ParamSpec(
        'servo.damping_ratio',
        float,
        1.0,
        "each joint servo's damping ratio",
        '',
        0.05,
        10.0,
        read_only=True,
        fills=('model.servo_damping_ratio',),
    ),
    ParamSpec(
        'physics.timestep_s',
        float,
        0.0005,
        "MuJoCo's step (a sample period is a whole number of them)",
        's',
        1e-5,
        0.01,
        read_only=True,
        fills=('model.timestep_s',),
    ),
    ParamSpec(
        'plate.position_m',
        list,
        [-0.4919, -0.1333, 0.3739],
        "a point of the plate's surface, in the base frame",
        'm',
        read_only=True,
        fills=(Fill('model.plate_position_m', _triple),),
    ),
    ParamSpec(
        'plate.normal',
        list,
        [0.0, 0.0, 1.0],
        "the plate surface's outward normal, in the base frame (+z: a table; horizontal: a wall)",
        '1',
        read_only=True,
        fills=(Fill('model.plate_normal', lambda v: unit_axis('plate.normal', v)),),
    ),
    ParamSpec(
        'plate.shape',
        str,
        'flat',
        'the surface: flat (a 400 x 400 mm plate) or cylinder (the top of one, under plate.position_m)',
        choices=PLATE_SHAPES,
        read_only=True,
        fills=('model.plate_shape',),
    ),
    ParamSpec(
        'plate.cylinder_radius_m',
        float,
        0.2,
        "the cylinder's radius (plate.shape cylinder)",
        'm',
        0.01,
        10.0,
        read_only=True,
        fills=('model.cylinder_radius_m',),
    ),
    ParamSpec(
        'plate.cylinder_axis',
        list,
        [0.0, 1.0, 0.0],
        "the cylinder's axis, in the base frame, perpendicular to plate.normal (plate.shape cylinder)",
        '1',
        read_only=True,
        fills=(Fill('model.cylinder_axis', lambda v: unit_axis('plate.cylinder_axis', v)),),
    ),
    ParamSpec(
        'plate.stiffness_n_per_m',
        float,
        1e4,
        "the plate's spring",
        'N/m',
        1.0,
        1e7,
        read_only=True,
        fills=('model.plate_stiffness_n_per_m',),
    ),
    # A damping elastomer's mount (loss factor about 0.5, damping ratio about half that), as a ratio
    # so that a stiffness sweep keeps the surface's kind.
    ParamSpec(
        'plate.damping_ratio',
        float,
        0.25,
        "the plate's damping, of critical (0.25: a fixture's damping elastomer mount; plain rubber 0.02-0.07)",
        '',
        0.0,
        10.0,
        read_only=True,
        fills=('model.plate_damping_ratio',),
    ),
    ParamSpec(
        'plate.mass_kg',
        float,
        1.0,
        "the plate's mass (its weight compensated)",
        'kg',
        1e-3,
        1e3,
        read_only=True,
        fills=('model.plate_mass_kg',),
    ),
    ParamSpec(
        'plate.friction',
        float,
        0.3,
        'sliding friction coefficient of the tool on the plate',
        '',
        0.0,
        5.0,
        read_only=True,
        fills=('model.friction',),
    ),
    # Eight timesteps: at two (1 ms) the tool's contact chattered while it slid (a 0.5 mm slip threw
    # the contact force between 0.4 and 20 N in consecutive samples); at eight it is still far stiffer
    # than the plate's spring.
    ParamSpec(
        'contact.time_constant_s',
        float,
        0.004,
        "the tool's contact: MuJoCo's time constant (stiff against the spring; below about 4 timesteps it chatters)",
        's',
        1e-4,
        0.1,
        read_only=True,
        fills=('model.contact_time_constant_s',),
    ),
    # Slower than the normal's, so that a slide's friction does not push the contact open
    # (sim_stage.arm.model).
    ParamSpec(
        'contact.friction_time_constant_s',
        float,
        0.1,
        "the contact's friction: MuJoCo's solreffriction time constant (faster pushes a sliding contact open)",
        's',
        1e-3,
        10.0,
        read_only=True,
        fills=('model.friction_time_constant_s',),
    ),
    # Its impedance ratio: the friction is Coulomb's down to a slow creep.
    ParamSpec(
        'contact.impratio',
        float,
        100.0,
        "MuJoCo's friction-to-normal impedance ratio (elliptic cones; lower lets the friction creep)",
        '',
        1.0,
        1e4,
        read_only=True,
        fills=('model.impratio',),
    ),
    *_sensor_rows('sensor.force', 'force_sensor', 'N', 0.05, 200.0, 0),  # a 6-axis cell of +-200 N
    ParamSpec(
        'sensor.dropout_probability',
        float,
        0.0,
        'chance that a sample (the whole wrench) is lost',
        '',
        0.0,
        1.0,
        read_only=True,
        # The whole wrench: the torque cell's is the force cell's (sim_stage.arm.arm.WrenchSensor).
        fills=('force_sensor.dropout_probability', 'torque_sensor.dropout_probability'),
    ),
    *_sensor_rows('sensor.torque', 'torque_sensor', 'N m', 0.002, 10.0, 1),  # and +-10 N m
    *SCHEDULING_PARAMS,
)


def check_home(config: ArmConfig, _: Values) -> None:
    if len(config.model.home_rad) != 6:
        msg = f'home_rad = {list(config.model.home_rad)!r} must give all 6 joints (rad, URDF order)'
        raise ParamsError(msg)


ARM: Table[ArmConfig] = Table(NODE_NAME, ARM_PARAMS, ArmConfig, (check_holds, check_home))

"""The sim_stage parameter table: one row per ROS parameter of the ``sim_stage`` node.

Each row holds its default, bounds and unit and the field it fills; the models' dataclasses
(sim_stage.models.plant_params.PlantParams, sim_stage.models.sensor.SensorParams) have none.
The defaults are a realistic axis (friction, a motor that saturates, the paper's 20 Hz position
loop); config/jhu_stage.yaml sets the calibrated JHU stage, each value with the figure it came
from. Physical properties may change while the stage runs, structural ones are read-only.
sim_stage.stage_config turns a parameter set checked against this table into the plant and
sensor models.
"""

from __future__ import annotations

from force_control.core.command import unit_axis
from force_control.errors import ParamsError
from force_control.paramspec import Fill, ParamSpec, Values
from force_control.ros.scheduling import SCHEDULING_PARAMS
from sim_stage.models.plant_params import INNER_LOOPS, schedule_from_flat
from sim_stage.models.sensor import MAX_LATENCY_SAMPLES, lowpass_samples
from sim_stage.servo_input import SERVO_INTERFACES

NODE_NAME = 'sim_stage'

MODES = ('realtime', 'lockstep')


def check_holds(_: object, v: Values) -> None:
    """A pause or a hold waits for nobody in real time: lockstep only (the stage's and the arm's check)."""
    for name, holds in (('paused', v.flag('paused')), ('hold_at_s', v.number('hold_at_s') > 0)):
        if holds and v.text('mode') != 'lockstep':
            value = v.flag(name) if name == 'paused' else v.number(name)
            msg = f"{name} = {value!r} needs mode 'lockstep' (mode is {v.text('mode')!r}): real time cannot wait"
            raise ParamsError(msg)


def start_position(initial_force_n: float, surface_m: float, stiffness_n_per_m: float, gap_m: float) -> float:
    """Where the axis starts (m): pressed into the surface by ``initial_force_n``, or ``gap_m`` off it.

    (A force on no stiffness is refused by stage_config's checks; here it starts at the surface.)
    """
    if initial_force_n > 0 and stiffness_n_per_m > 0:
        return surface_m + initial_force_n / stiffness_n_per_m
    return surface_m - gap_m


STAGE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'mode',
        str,
        'realtime',
        'realtime: paced by the wall clock; lockstep: publishes '
        '/clock and steps only when the command for the last sample has arrived',
        choices=MODES,
        read_only=True,
    ),
    ParamSpec(
        'rate_hz',
        float,
        1000.0,
        'servo and sample rate; dt = 1/rate_hz',
        'Hz',
        10.0,
        10000.0,
        read_only=True,
        fills=(Fill('dt_s', lambda hz: 1.0 / hz),),
    ),
    ParamSpec('frame_id', str, 'ft_sensor', 'frame_id of the published wrench', read_only=True),
    ParamSpec('joint_name', str, 'axis', 'name of the joint in /joint_states', read_only=True),
    ParamSpec(
        'publish_ground_truth',
        bool,
        True,
        "publish each sample's ground truth (true contact force, position, velocity, the servo's "
        'velocity reference, the stiffness) on ~/ground_truth, for recorders and analysis (each sample '
        'while something subscribes to it)',
        read_only=True,
    ),
    ParamSpec(
        'command_timeout_ms',
        float,
        50.0,
        'real time: with no command for this long the servo is commanded to rest (a controller that died)',
        'ms',
        1.0,
        1e5,
        read_only=True,
    ),
    ParamSpec(
        'lockstep_timeout_s',
        float,
        2.0,
        'lockstep: report a stalled controller after waiting this long for a command',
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
        'before free-running with zero commands',
        's',
        0.0,
        1e4,
        read_only=True,
    ),
    ParamSpec(
        'paused',
        bool,
        False,
        'lockstep: hold before publishing the next sample while true '
        '(start paused to let every recorder match first, then set false)',
    ),
    ParamSpec(
        'hold_at_s',
        float,
        0.0,
        'lockstep: hold, as if paused, before publishing the '
        'sample at this time: a run of exactly hold_at_s / dt samples (0: never)',
        's',
        0.0,
        1e9,
    ),
    ParamSpec(
        'servo_interface',
        str,
        'velocity',
        'what the servo takes: velocity (Float64MultiArray, m/s, on velocity_controller/commands), '
        'position (Float64MultiArray, m, on forward_position_controller/commands: a P position loop with '
        'velocity feed-forward around the velocity loop) or twist (TwistStamped on servo_node/delta_twist_cmds)',
        choices=SERVO_INTERFACES,
        read_only=True,
        fills=(
            'servo.interface',
            Fill('plant.servo_interface', lambda kind: 'position' if kind == 'position' else 'velocity'),
        ),
    ),
    ParamSpec(
        'position.k_p_per_s',
        float,
        62.9,  # calibrated to the paper's 20 Hz position bandwidth (config/jhu_stage.yaml)
        'position servo: the position loop gain (velocity command per metre of error)',
        '1/s',
        0.0,
        1e6,
        fills=('plant.k_p_per_s',),
    ),
    ParamSpec(
        'twist.frame_id',
        str,
        'ft_sensor',
        'twist servo: the frame a twist must be in',
        read_only=True,
        fills=('servo.twist_frame_id',),
    ),
    ParamSpec(
        'twist.axis',
        list,
        [0.0, 0.0, 1.0],
        "twist servo: the stage's axis in twist.frame_id (unit vector)",
        '1',
        read_only=True,
        fills=(Fill('servo.twist_axis', lambda values: unit_axis('twist.axis', values)),),
    ),
    ParamSpec('mass_kg', float, 412.0, 'moving mass of the axis', 'kg', 1e-3, 1e5, fills=('plant.mass_kg',)),
    ParamSpec(
        'inner_loop',
        str,
        'p',
        'inner velocity servo: P, PI, or exact tracking',
        choices=INNER_LOOPS,
        read_only=True,
        fills=('plant.inner_loop',),
    ),
    ParamSpec(
        'k_v_ns_per_m',
        float,
        30000.0,
        'velocity loop gain',
        'N s/m',
        0.0,
        1e8,
        fills=('plant.k_v_ns_per_m',),
    ),
    ParamSpec(
        'k_i_n_per_m',
        float,
        0.0,
        'velocity loop integral gain (PI only)',
        'N/m',
        0.0,
        1e12,
        fills=('plant.k_i_n_per_m',),
    ),
    ParamSpec(
        'force_limit_n',
        float,
        5000.0,
        'peak motor force (torque-speed line at rest)',
        'N',
        1e-3,
        1e7,
        fills=('plant.force_limit_n',),
    ),
    ParamSpec(
        'no_load_speed_m_per_s',
        float,
        1.0,
        'speed at which the available motor force falls to zero',
        'm/s',
        1e-4,
        1e3,
        fills=('plant.no_load_speed_m_per_s',),
    ),
    ParamSpec(
        'command_limit_m_per_s',
        float,
        1.0,
        'servo clips the velocity command to +-this',
        'm/s',
        1e-6,
        1e3,
        fills=('plant.command_limit_m_per_s',),
    ),
    ParamSpec('coulomb_n', float, 0.5, 'Coulomb (sliding) friction', 'N', 0.0, 1e5, fills=('plant.coulomb_n',)),
    ParamSpec(
        'stiction_n',
        float,
        0.8,
        'break-away (static) friction, >= coulomb_n',
        'N',
        0.0,
        1e5,
        fills=('plant.stiction_n',),
    ),
    ParamSpec(
        'stribeck_velocity_m_per_s',
        float,
        1e-3,
        'speed over which friction falls from stiction to Coulomb',
        'm/s',
        1e-9,
        10.0,
        fills=('plant.stribeck_velocity_m_per_s',),
    ),
    ParamSpec(
        'viscous_ns_per_m', float, 50.0, 'viscous friction', 'N s/m', 0.0, 1e6, fills=('plant.viscous_ns_per_m',)
    ),
    ParamSpec(
        'stick_velocity_m_per_s',
        float,
        1e-6,
        'speed below which the axis may stick (Karnopp band)',
        'm/s',
        1e-12,
        1e-2,
        fills=('plant.stick_velocity_m_per_s',),
    ),
    ParamSpec(
        'surface_position_m',
        float,
        0.0,
        'position of the undeformed surface',
        'm',
        -10.0,
        10.0,
        read_only=True,
        fills=('plant.surface_position_m',),
    ),
    ParamSpec(
        'stiffness_n_per_m',
        float,
        86.9,
        'environment stiffness (live: change it to emulate a compliance change)',
        'N/m',
        0.0,
        1e9,
        fills=('plant.stiffness_n_per_m',),
    ),
    ParamSpec(
        'stiffness_schedule',
        list,
        [],
        'stiffness steps in time as flat pairs [t0_s, k0_n_per_m, t1_s, k1_n_per_m, ...]',
        's, N/m',
        read_only=True,
        fills=(Fill('plant.stiffness_schedule', schedule_from_flat),),
    ),
    ParamSpec(
        'backdrivable',
        bool,
        True,
        "whether the contact force acts on the axis (false: the paper's assumption B1)",
        read_only=True,
        fills=('plant.backdrivable',),
    ),
    ParamSpec(
        'substeps',
        int,
        1,
        'Runge-Kutta substeps per servo period',
        '',
        1,
        1000,
        read_only=True,
        fills=('plant.substeps',),
    ),
    ParamSpec(
        'initial_force_n',
        float,
        0.0,
        'start at rest pressing with this force',
        'N',
        0.0,
        1e4,
        read_only=True,
        fills=(
            Fill(
                'plant.initial_position_m', start_position, ('surface_position_m', 'stiffness_n_per_m', 'initial_gap_m')
            ),
        ),
    ),
    ParamSpec(
        'initial_gap_m',
        float,
        0.0,
        'start at rest this far off the surface (exclusive with initial_force_n)',
        'm',
        0.0,
        10.0,
        read_only=True,
    ),
    ParamSpec(
        'sensor.force_axis',
        list,
        [0.0, 0.0, 1.0],
        'unit vector in frame_id along which the wrench carries the contact force (a sensor mounted '
        'the other way up reads it along [0, 0, -1])',
        '1',
        read_only=True,
        fills=(Fill('force_axis', lambda values: unit_axis('sensor.force_axis', values)),),
    ),
    ParamSpec(
        'sensor.noise_std_n',
        float,
        1e-4,
        'sensor noise standard deviation',
        'N',
        0.0,
        10.0,
        fills=('sensor.noise_std_n',),
    ),
    ParamSpec('sensor.bias_n', float, 0.0, 'sensor bias (tare it out)', 'N', -100.0, 100.0, fills=('sensor.bias_n',)),
    ParamSpec(
        'sensor.range_n',
        float,
        2.0,
        'sensor full scale, +-',
        'N',
        1e-6,
        1e5,
        read_only=True,
        fills=('sensor.range_n',),
    ),
    ParamSpec(
        'sensor.bits',
        int,
        16,
        'converter resolution over the range (0: none)',
        'bit',
        0,
        32,
        read_only=True,
        fills=('sensor.bits',),
    ),
    ParamSpec(
        'sensor.latency_samples',
        int,
        0,
        'samples between force and its reading',
        '',
        0,
        MAX_LATENCY_SAMPLES,
        read_only=True,
        fills=('sensor.latency_samples',),
    ),
    ParamSpec(
        'sensor.lowpass_hz',
        float,
        0.0,
        "cut-off of the cell's first-order low-pass (0: none)",
        'Hz',
        0.0,
        1e5,
        read_only=True,
        fills=(Fill('sensor.lowpass_samples', lowpass_samples, uses=('rate_hz',)),),
    ),
    ParamSpec(
        'sensor.dropout_probability',
        float,
        0.0,
        'chance that a sample is lost',
        '',
        0.0,
        1.0,
        fills=('sensor.dropout_probability',),
    ),
    ParamSpec(
        'sensor.seed',
        int,
        0,
        'seed of the noise and dropout streams',
        '',
        0,
        2**63 - 1,
        read_only=True,
        fills=('sensor.seed',),
    ),
    *SCHEDULING_PARAMS,
)

"""The stage's configuration: a parameter set of the ``sim_stage`` table turned into models.

``stage_config`` validates a parameter set against ``STAGE_PARAMS`` (sim_stage.params),
cross-checks it and builds the frozen ``StageConfig`` (plant, sensor, step, servo input) that
the stage node and the offline simulator build the stage from; ``load_stage`` does the same
from defaults, params files and overrides, and ``StageConfig.scenario`` gives the closed loop
a lockstep graph of the stage and a controller runs, for the offline simulator.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from force_control.core.command import project, unit_axis
from force_control.core.controller import ControllerConfig
from force_control.errors import ForceControlError, ParamsError
from force_control.paramspec import Values, load, validate
from sim_stage.models.plant_params import PlantParams, schedule_from_flat
from sim_stage.models.sensor import SensorParams
from sim_stage.params import NODE_NAME, STAGE_PARAMS
from sim_stage.scenario import Scenario
from sim_stage.servo_input import ServoInput


@dataclass(frozen=True)
class StageConfig:
    """Everything the offline simulator or the stage node needs to build the stage."""

    plant: PlantParams
    sensor: SensorParams
    dt_s: float
    servo: ServoInput = field(default_factory=ServoInput)
    force_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # the sensor-frame axis of the force (unit)

    def servo_gain(self, controller: ControllerConfig) -> float:
        """What the servo makes of one unit of the controller's command: 1 (m/s or m), or for a
        twist, the cosine between the two twist axes. ParamsError if the
        controller's command interface is not the one this stage's servo takes."""
        interface = controller.command.interface
        if interface != self.servo.interface:
            msg = (
                f"the controller's command_interface {interface!r} cannot drive a stage whose "
                f'servo_interface is {self.servo.interface!r}: set both the same'
            )
            raise ParamsError(msg)
        if interface == 'twist':
            frames = (controller.command.twist_frame_id, self.servo.twist_frame_id)
            if frames[0] != frames[1]:
                msg = (
                    f"the controller's twists are in frame {frames[0]!r} but the stage takes them in "
                    f'{frames[1]!r} (twist.frame_id of each): set both the same'
                )
                raise ParamsError(msg)
            return project(self.servo.twist_axis, controller.command.twist_axis)
        return 1.0

    def scenario(self, controller: ControllerConfig, duration_s: float, label: str = '') -> Scenario:
        """The closed loop a lockstep graph of this stage and ``controller`` runs for ``duration_s``
        (s): what the offline simulator computes for it, sample for sample."""
        if controller.use_topic:
            msg = 'reference.type topic: the desired force comes from a topic, which the offline simulator has not got'
            raise ParamsError(msg)
        return Scenario(
            command=controller.command,
            servo_gain=self.servo_gain(controller),
            law=controller.law,
            reference=controller.reference,
            plant=self.plant,
            sensor=self.sensor,
            duration_s=duration_s,
            dt_s=self.dt_s,
            feedforward=controller.feedforward,
            limits=controller.limits,
            label=label,
        )


def stage_config(values: Mapping[str, object]) -> StageConfig:
    """Build the plant and sensor models from a parameter set (validated, cross-checked)."""
    v = Values(validate(STAGE_PARAMS, values, 'sim_stage parameters'))
    initial_force = v.number('initial_force_n')
    initial_gap = v.number('initial_gap_m')
    if initial_force > 0 and initial_gap > 0:
        msg = (
            f'initial_force_n = {initial_force!r} and initial_gap_m = {initial_gap!r}: '
            'a stage cannot start both pressing and off the surface; set one to 0'
        )
        raise ParamsError(msg)
    for name, holds in (('paused', v.flag('paused')), ('hold_at_s', v.number('hold_at_s') > 0)):
        if holds and v.text('mode') != 'lockstep':
            msg = f"{name} = {values[name]!r} needs mode 'lockstep' (mode is {v.text('mode')!r}): real time cannot wait"
            raise ParamsError(msg)
    stiffness = v.number('stiffness_n_per_m')
    surface = v.number('surface_position_m')
    if initial_force > 0 and stiffness <= 0:
        msg = f'initial_force_n = {initial_force!r} needs stiffness_n_per_m > 0'
        raise ParamsError(msg)
    start = surface + initial_force / stiffness if initial_force > 0 else surface - initial_gap
    plant = PlantParams(
        mass_kg=v.number('mass_kg'),
        inner_loop=v.text('inner_loop'),
        k_v_ns_per_m=v.number('k_v_ns_per_m'),
        k_i_n_per_m=v.number('k_i_n_per_m'),
        force_limit_n=v.number('force_limit_n'),
        no_load_speed_m_per_s=v.number('no_load_speed_m_per_s'),
        command_limit_m_per_s=v.number('command_limit_m_per_s'),
        coulomb_n=v.number('coulomb_n'),
        stiction_n=v.number('stiction_n'),
        stribeck_velocity_m_per_s=v.number('stribeck_velocity_m_per_s'),
        viscous_ns_per_m=v.number('viscous_ns_per_m'),
        stick_velocity_m_per_s=v.number('stick_velocity_m_per_s'),
        surface_position_m=surface,
        stiffness_n_per_m=stiffness,
        stiffness_schedule=schedule_from_flat(v.numbers('stiffness_schedule')),
        backdrivable=v.flag('backdrivable'),
        substeps=v.integer('substeps'),
        initial_position_m=start,
        servo_interface='position' if v.text('servo_interface') == 'position' else 'velocity',
        k_p_per_s=v.number('position.k_p_per_s'),
    )
    try:
        servo = ServoInput(
            v.text('servo_interface'), v.text('twist.frame_id'), unit_axis('twist.axis', v.numbers('twist.axis'))
        )
        force_axis = unit_axis('sensor.force_axis', v.numbers('sensor.force_axis'))
    except ForceControlError as exc:
        msg = f'sim_stage parameters: {exc}'
        raise ParamsError(msg) from None
    sensor = SensorParams(
        noise_std_n=v.number('sensor.noise_std_n'),
        bias_n=v.number('sensor.bias_n'),
        range_n=v.number('sensor.range_n'),
        bits=v.integer('sensor.bits'),
        latency_samples=v.integer('sensor.latency_samples'),
        dropout_probability=v.number('sensor.dropout_probability'),
        seed=v.integer('sensor.seed'),
    )
    return StageConfig(plant=plant, sensor=sensor, dt_s=1.0 / v.number('rate_hz'), servo=servo, force_axis=force_axis)


def load_stage(paths: Iterable[Path] = (), overrides: Mapping[str, object] | None = None) -> StageConfig:
    """Stage config from defaults, params files (in order) and explicit overrides."""
    values: dict[str, object] = dict(load(STAGE_PARAMS, NODE_NAME, paths))
    values.update(overrides or {})
    return stage_config(values)

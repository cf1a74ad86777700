"""The stage's configuration: a parameter set of the ``sim_stage`` table turned into models.

``STAGE`` builds the frozen ``StageConfig`` (plant, sensor, step, servo input) that the stage
node and the offline simulator build the stage from, generically from the rows of
``STAGE_PARAMS`` (sim_stage.params: each names the field it fills), then cross-checks it;
``stage_config`` and ``load_stage`` are its two entries (a value set; defaults, params files
and overrides), and ``StageConfig.scenario`` gives the closed loop a lockstep graph of the
stage and a controller runs, for the offline simulator.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from force_control.core.command import project
from force_control.core.controller import ControllerConfig
from force_control.errors import ParamsError
from force_control.paramspec import Table, Values
from sim_stage.models.plant_params import PlantParams, check_plant
from sim_stage.models.sensor import SensorParams
from sim_stage.params import NODE_NAME, STAGE_PARAMS, check_holds
from sim_stage.scenario import Scenario
from sim_stage.servo_input import ServoInput


@dataclass(frozen=True)
class StageConfig:
    """Everything the offline simulator or the stage node needs to build the stage."""

    plant: PlantParams
    sensor: SensorParams
    dt_s: float
    servo: ServoInput
    force_axis: tuple[float, float, float]  # the sensor-frame axis of the force (unit)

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


def check_models(config: StageConfig, _: Values) -> None:
    """The plant's cross checks (sim_stage.models.plant_params.check_plant)."""
    check_plant(config.plant)


def check_start(config: StageConfig, v: Values) -> None:
    """The stage starts either pressing or off the surface, and pressing needs a stiffness."""
    initial_force, initial_gap = v.number('initial_force_n'), v.number('initial_gap_m')
    if initial_force > 0 and initial_gap > 0:
        msg = (
            f'initial_force_n = {initial_force!r} and initial_gap_m = {initial_gap!r}: '
            'a stage cannot start both pressing and off the surface; set one to 0'
        )
        raise ParamsError(msg)
    if initial_force > 0 and config.plant.stiffness_n_per_m <= 0:
        msg = f'initial_force_n = {initial_force!r} needs stiffness_n_per_m > 0'
        raise ParamsError(msg)


STAGE: Table[StageConfig] = Table(NODE_NAME, STAGE_PARAMS, StageConfig, (check_models, check_start, check_holds))


def stage_config(values: Mapping[str, object]) -> StageConfig:
    """Build the plant and sensor models from a parameter set (validated, cross-checked)."""
    return STAGE.build(values)


def load_stage(paths: Iterable[Path] = (), overrides: Mapping[str, object] | None = None) -> StageConfig:
    """Stage config from defaults, params files (in order) and explicit overrides."""
    return STAGE.load(paths, overrides)

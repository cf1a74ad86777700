"""What the offline simulators take and give: a closed-loop ``Scenario`` and its ``Trajectories``.

A scenario is a law, a reference, a plant and a sensor, run for a duration at a fixed step;
its trajectories are the per-sample records (force, reading, commands, estimate, state, flags,
safe stop) that the vectorised ``simulate`` (sim_stage.offline) and the step-by-step
``simulate_stepwise`` (sim_stage.stepwise) both return, on the node's own time base
(force_control.core.timebase.sample_times_s); ``SimulationError`` is what they raise for a
scenario set they cannot run.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.config import DEFAULTS
from force_control.core.command import CommandParams
from force_control.core.laws import LawParams
from force_control.core.reference import ReferenceParams
from force_control.core.safety import SafetyLimits
from force_control.errors import ForceControlError
from sim_stage.models.plant_params import PlantParams
from sim_stage.models.sensor import SensorParams

FloatArray = npt.NDArray[np.float64]


class SimulationError(ForceControlError):
    """A scenario set cannot be simulated (e.g. mixed time steps)."""


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: what runs, for how long, at which step."""

    law: LawParams
    reference: ReferenceParams
    plant: PlantParams
    sensor: SensorParams
    duration_s: float = 20.0
    dt_s: float = 1e-3
    feedforward: str = 'secant'
    limits: SafetyLimits = DEFAULTS.limits
    label: str = ''
    command: CommandParams = DEFAULTS.command
    servo_gain: float = 1.0  # what the servo makes of a unit command (a twist: the axes' cosine)

    @property
    def steps(self) -> int:
        """Number of samples: t_n = n dt for n = 0 .. steps - 1."""
        return round(self.duration_s / self.dt_s)

    @property
    def dt_ns(self) -> int:
        """The step in integer nanoseconds, as the stage stamps its samples."""
        return round(self.dt_s * 1e9)


# The per-sample float records a simulator fills, each (scenario, sample), and the
# Trajectories field each becomes (Trajectories.from_records).
RECORDS = {
    'force': 'force_n',
    'measured': 'measured_n',
    'command': 'command_m_per_s',
    'arm': 'arm_command',
    'gamma_hat': 'gamma_hat',
    'position': 'position_m',
    'velocity': 'velocity_m_per_s',
    'effort': 'effort_n',
    'reference': 'velocity_reference_m_per_s',
    'stiffness': 'stiffness_n_per_m',
}


def empty_records(scenarios: int, steps: int) -> dict[str, FloatArray]:
    """One (scenario, sample) array per record, for a simulator to fill."""
    return {name: np.empty((scenarios, steps)) for name in RECORDS}


@dataclass(frozen=True)
class Trajectories:
    """Per-sample records of a set of scenarios; arrays are (scenario, sample)."""

    scenarios: tuple[Scenario, ...]
    time_s: FloatArray  # (sample,)
    force_n: FloatArray  # true contact force at t_n
    measured_n: FloatArray  # sensor reading of sample n (NaN: dropped)
    desired_n: FloatArray
    desired_rate_n_per_s: FloatArray  # the rate the feed-forward used
    command_m_per_s: FloatArray  # u_n, the law's velocity (m/s)
    arm_command: FloatArray  # c_n, what the arm was sent and held over [t_n, t_n+1] (m/s, or m)
    gamma_hat: FloatArray  # estimate after sample n
    position_m: FloatArray
    velocity_m_per_s: FloatArray
    effort_n: FloatArray  # the servo's force at t_n, as the stage's joint state reports it
    velocity_reference_m_per_s: FloatArray  # what the servo asked of its velocity loop at t_n
    stiffness_n_per_m: FloatArray  # the environment's stiffness at t_n
    flags: npt.NDArray[np.int64]
    stop: npt.NDArray[np.int64]  # the latched safe stop's StopReason code, 0 running

    @classmethod
    def from_records(
        cls,
        scenarios: tuple[Scenario, ...],
        time_s: FloatArray,
        records: Mapping[str, FloatArray],
        desired_n: FloatArray,
        desired_rate_n_per_s: FloatArray,
        flags: npt.NDArray[np.int64],
        stop: npt.NDArray[np.int64],
    ) -> Trajectories:
        """The trajectories of a simulator's filled ``records`` (:func:`empty_records`): both
        simulators build theirs here, so they cannot name a record differently."""
        fields = {field_name: records[name] for name, field_name in RECORDS.items()}
        return cls(
            scenarios=scenarios,
            time_s=time_s,
            desired_n=desired_n,
            desired_rate_n_per_s=desired_rate_n_per_s,
            flags=flags,
            stop=stop,
            **fields,
        )

    @property
    def force_error_n(self) -> FloatArray:
        """df = f - f_d with the true force (N)."""
        return self.force_n - self.desired_n

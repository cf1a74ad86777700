"""The offline simulator: many closed-loop scenarios at once, with the real loop's timing.

A scenario is a law, a reference, a plant and a sensor. Each sample n of each scenario runs
exactly what the node graph runs::

    f_n   = contact force of the plant state at t_n = n dt   (stiffness k(t_n))
    m_n   = sensor reading of sample n (latency, noise, converter), NaN if dropped
    u_n   = law step on m_n, f_d(t_n), rate(t_n)             (a dropped sample holds u_{n-1})
            behind the controller core's safety watchdog: a reading that is over-range or
            over-force, or no sample for longer than the sensor timeout, latches the safe stop
            and u is zero from then on (there is no reset offline)
    c_n   = the arm's command for u_n (force_control.core.command: a joint velocity, a position
            integrated from the measured x_n, or a twist's speed, times the servo's gain)
    plant advances over [t_n, t_n+1] with c_n held

The per-sample maths are the same compiled kernels the single-step classes call
(``law_step``, ``reading_stop``, ``is_stale``, ``sensor_measure``, ``plant_step``);
``simulate`` runs them in one compiled loop over scenarios and samples, ``simulate_stepwise``
drives the controller node's own core (force_control.core.controller), the sensor and the
plant from Python and exists to prove the two agree. References, stiffness schedules and random draws are
computed up front, vectorised.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from force_control.core import command as arm
from force_control.core import laws
from force_control.core.command import CommandParams
from force_control.core.controller import ControllerConfig, ControllerCore
from force_control.core.jit import kernel
from force_control.core.laws import LawParams, law_flags, law_step
from force_control.core.reference import ReferenceParams, sampled
from force_control.core.safety import SafetyLimits, StopReason, is_stale, reading_stop
from force_control.errors import ForceControlError
from force_control.protocol import STATE_FIELDS
from sim_stage.models import plant as plant_model
from sim_stage.models import sensor as sensor_model
from sim_stage.models.plant import Plant, PlantParams, contact_force, plant_step
from sim_stage.models.sensor import Sensor, SensorParams, SensorStreams, sensor_measure

FloatArray = npt.NDArray[np.float64]
_STALE = int(StopReason.STALE)
Progress = Callable[[int, int, float], None]


class SimulationError(ForceControlError):
    """A scenario set cannot be simulated (e.g. mixed time steps)."""


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: what runs, for how long, at which step."""

    law: LawParams
    reference: ReferenceParams
    plant: PlantParams = field(default_factory=PlantParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    duration_s: float = 20.0
    dt_s: float = 1e-3
    feedforward: str = 'secant'
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    label: str = ''
    command: CommandParams = field(default_factory=CommandParams)
    servo_gain: float = 1.0  # what the servo makes of a unit command (a twist: the axes' cosine)

    @property
    def steps(self) -> int:
        """Number of samples: t_n = n dt for n = 0 .. steps - 1."""
        return round(self.duration_s / self.dt_s)

    @property
    def dt_ns(self) -> int:
        """The step in integer nanoseconds, as the stage stamps its samples."""
        return round(self.dt_s * 1e9)


def sample_times_s(steps: int, dt_ns: int) -> FloatArray:
    """t_n = n dt (s), computed from integer nanoseconds exactly as a node does from stamps."""
    times: FloatArray = np.arange(steps, dtype=np.int64) * dt_ns / 1e9
    return times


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
    flags: npt.NDArray[np.int64]
    stop: npt.NDArray[np.int64]  # the latched safe stop's StopReason code, 0 running

    @property
    def force_error_n(self) -> FloatArray:
        """df = f - f_d with the true force (N)."""
        return self.force_n - self.desired_n


@kernel
def _run(
    law_p: FloatArray,
    law_s: FloatArray,
    arm_p: FloatArray,
    arm_s: FloatArray,
    servo_gain: FloatArray,
    plant_p: FloatArray,
    plant_s: FloatArray,
    sensor_p: FloatArray,
    history: FloatArray,
    desired: FloatArray,
    rate: FloatArray,
    stiffness: FloatArray,
    normals: FloatArray,
    uniforms: FloatArray,
    held: FloatArray,
    last_sample: npt.NDArray[np.int64],
    limits: FloatArray,
    stop: npt.NDArray[np.int64],
    dt_s: float,
    dt_ns: int,
    first: int,
    last: int,
    out_force: FloatArray,
    out_measured: FloatArray,
    out_command: FloatArray,
    out_arm: FloatArray,
    out_gamma_hat: FloatArray,
    out_position: FloatArray,
    out_velocity: FloatArray,
    out_flags: npt.NDArray[np.int64],
    out_stop: npt.NDArray[np.int64],
) -> None:
    """Samples first .. last - 1 of every scenario (rows), in place."""
    for i in range(law_p.shape[0]):
        lp, ls, pp, ps, sp, hist = law_p[i], law_s[i], plant_p[i], plant_s[i], sensor_p[i], history[i]
        ap, as_ = arm_p[i], arm_s[i]
        command = held[i, 0]  # the law's last velocity
        sent = held[i, 1]  # the arm's last command, held over a dropped sample
        for n in range(first, last):
            k = stiffness[i, n]
            force = contact_force(pp, ps[plant_model.S_POSITION], k)
            reading = sensor_measure(sp, hist, n, force, normals[i, n], uniforms[i, n])
            if not math.isnan(reading):
                if stop[i] == 0:
                    stop[i] = reading_stop(limits[i, 0], limits[i, 1], 0.0, reading)
                if stop[i] == 0:
                    # The law is told how long its previous command was held: longer after a drop.
                    since = (n - last_sample[i]) * dt_s if last_sample[i] >= 0 else dt_s
                    command = law_step(lp, ls, reading, desired[i, n], rate[i, n], since)
                else:
                    command = 0.0
                sent = arm.command_step(ap, as_, command, ps[plant_model.S_POSITION], stop[i] != 0)
                ls[laws.S_LEAD_LIMITED] = as_[arm.S_LIMITED]
                last_sample[i] = n
            elif stop[i] == 0 and last_sample[i] >= 0:
                if is_stale(last_sample[i] * dt_ns, n * dt_ns, int(limits[i, 2])):
                    stop[i] = _STALE
                    command = 0.0
                    # The node holds the position of the last sample it served.
                    sent = arm.command_step(ap, as_, 0.0, as_[arm.S_MEASURED], True)
            out_force[i, n] = force
            out_measured[i, n] = reading
            out_command[i, n] = command
            out_arm[i, n] = sent
            out_gamma_hat[i, n] = ls[laws.S_GAMMA_HAT]
            out_position[i, n] = ps[plant_model.S_POSITION]
            out_velocity[i, n] = ps[plant_model.S_VELOCITY]
            out_flags[i, n] = law_flags(ls)
            out_stop[i, n] = stop[i]
            plant_step(pp, ps, sent * servo_gain[i], k, dt_s)
        held[i, 0] = command
        held[i, 1] = sent


def _common(scenarios: Sequence[Scenario]) -> tuple[float, int]:
    if not scenarios:
        msg = 'no scenarios to simulate'
        raise SimulationError(msg)
    dts = {s.dt_s for s in scenarios}
    if any(abs(s.dt_ns - s.dt_s * 1e9) > 1e-6 for s in scenarios):
        msg = f'dt_s {sorted(dts)} must be a whole number of nanoseconds'
        raise SimulationError(msg)
    steps = {s.steps for s in scenarios}
    if len(dts) != 1 or len(steps) != 1:
        msg = f'scenarios must share dt_s and duration_s; got dt {sorted(dts)}, steps {sorted(steps)}'
        raise SimulationError(msg)
    return dts.pop(), steps.pop()


def simulate(scenarios: Sequence[Scenario], progress: Progress | None = None, chunk_s: float = 2.0) -> Trajectories:
    """Run all ``scenarios`` (same dt and duration) in one compiled loop.

    ``progress(done_samples, total_samples, elapsed_wall_s)`` is called after each chunk of
    ``chunk_s`` simulated seconds.
    """
    dt, steps = _common(scenarios)
    count = len(scenarios)
    t = sample_times_s(steps, scenarios[0].dt_ns)
    desired = np.empty((count, steps))
    rate = np.empty((count, steps))
    stiffness = np.empty((count, steps))
    normals = np.empty((count, steps))
    uniforms = np.empty((count, steps))
    for i, sc in enumerate(scenarios):
        desired[i], rate[i] = sampled(sc.reference, t, dt, sc.feedforward)
        stiffness[i] = sc.plant.stiffness_at(t)
        normals[i], uniforms[i] = SensorStreams(sc.sensor.seed).draw(steps)
    law_p = np.stack([sc.law.to_array() for sc in scenarios])
    law_s = np.stack([sc.law.initial_state() for sc in scenarios])
    arm_p = np.stack([sc.command.to_array(sc.dt_s) for sc in scenarios])
    arm_s = np.stack([arm.initial_state() for _ in scenarios])
    servo_gain = np.array([sc.servo_gain for sc in scenarios])
    plant_p = np.stack([sc.plant.to_array() for sc in scenarios])
    plant_s = np.stack([sc.plant.initial_state() for sc in scenarios])
    sensor_p = np.stack([sc.sensor.to_array() for sc in scenarios])
    history = np.zeros((count, sensor_model.MAX_LATENCY_SAMPLES + 1))
    held = np.zeros((count, 2))
    # Before the first command a position servo holds where it starts.
    held[:, 1] = [sc.plant.initial_position_m if sc.plant.servo_interface == 'position' else 0.0 for sc in scenarios]
    last_sample = np.full(count, -1, dtype=np.int64)
    limits = np.array(
        [[s.limits.force_limit_n, s.limits.sensor_range_n, float(s.limits.sensor_timeout_ns)] for s in scenarios]
    )
    stop = np.zeros(count, dtype=np.int64)
    out = {
        name: np.empty((count, steps))
        for name in ('force', 'measured', 'command', 'arm', 'gamma_hat', 'position', 'velocity')
    }
    flags = np.empty((count, steps), dtype=np.int64)
    out_stop = np.empty((count, steps), dtype=np.int64)
    chunk = max(1, round(chunk_s / dt))
    started = time.perf_counter()
    for first in range(0, steps, chunk):
        last = min(steps, first + chunk)
        _run(
            law_p,
            law_s,
            arm_p,
            arm_s,
            servo_gain,
            plant_p,
            plant_s,
            sensor_p,
            history,
            desired,
            rate,
            stiffness,
            normals,
            uniforms,
            held,
            last_sample,
            limits,
            stop,
            dt,
            scenarios[0].dt_ns,
            first,
            last,
            out['force'],
            out['measured'],
            out['command'],
            out['arm'],
            out['gamma_hat'],
            out['position'],
            out['velocity'],
            flags,
            out_stop,
        )
        if progress is not None:
            progress(last, steps, time.perf_counter() - started)
    return Trajectories(
        scenarios=tuple(scenarios),
        time_s=t,
        force_n=out['force'],
        measured_n=out['measured'],
        desired_n=desired,
        desired_rate_n_per_s=rate,
        command_m_per_s=out['command'],
        arm_command=out['arm'],
        gamma_hat=out['gamma_hat'],
        position_m=out['position'],
        velocity_m_per_s=out['velocity'],
        flags=flags,
        stop=out_stop,
    )


def simulate_stepwise(scenario: Scenario) -> Trajectories:
    """The same closed loop driven sample by sample through the controller core, Sensor and Plant.

    Sample n is stamped n dt (ns) and arrives at that time; the core's staleness watch runs
    at every sample time, as the node's timer does between samples.
    """
    dt, steps, dt_ns = scenario.dt_s, scenario.steps, scenario.dt_ns
    plant = Plant(scenario.plant, dt)
    sensor = Sensor(scenario.sensor)
    core = ControllerCore(
        ControllerConfig(
            scenario.law,
            scenario.reference,
            scenario.feedforward,
            scenario.limits,
            period_s=dt,
            command=scenario.command,
        )
    )
    t = sample_times_s(steps, dt_ns)
    desired, rate = sampled(scenario.reference, t, dt, scenario.feedforward)
    rows = {
        name: np.empty((1, steps))
        for name in ('force', 'measured', 'command', 'arm', 'gamma_hat', 'position', 'velocity')
    }
    flags = np.empty((1, steps), dtype=np.int64)
    stop = np.empty((1, steps), dtype=np.int64)
    velocity_field = STATE_FIELDS.index('xd_dot_m_per_s')
    command = 0.0
    sent = plant.rest_command()
    for n in range(steps):
        force = plant.contact_force_n()
        reading = sensor.measure(force)
        dropped = math.isnan(reading)
        if not dropped:
            answer = core.sample(n * dt_ns, reading, n * dt_ns, position_m=plant.position_m)
            assert answer is not None and answer.state is not None  # stamps rise: every sample is controlled
            command, sent = answer.state[velocity_field], answer.command
        core.watch(n * dt_ns, found_sample=not dropped)
        if core.stop:
            command, sent = 0.0, core.held_command  # latched, and there is no reset offline
        core.notices.clear()
        rows['force'][0, n] = force
        rows['measured'][0, n] = reading
        rows['command'][0, n] = command
        rows['arm'][0, n] = sent
        rows['gamma_hat'][0, n] = core.law.gamma_hat
        rows['position'][0, n] = plant.position_m
        rows['velocity'][0, n] = plant.velocity_m_per_s
        flags[0, n] = core.law.flags
        stop[0, n] = core.stop
        plant.step(sent * scenario.servo_gain)
    return Trajectories(
        scenarios=(scenario,),
        time_s=t,
        force_n=rows['force'],
        measured_n=rows['measured'],
        desired_n=desired[None, :],
        desired_rate_n_per_s=rate[None, :],
        command_m_per_s=rows['command'],
        arm_command=rows['arm'],
        gamma_hat=rows['gamma_hat'],
        position_m=rows['position'],
        velocity_m_per_s=rows['velocity'],
        flags=flags,
        stop=stop,
    )

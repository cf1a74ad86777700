"""Re-derive the stage calibration and compare the model's inner-loop figures with the paper's.

``derived_mass_kg`` inverts the paper's velocity-error figure for a first-order P velocity
loop; ``calibration_figures`` runs the calibrated stage in closed loop (offline) and measures
each inner-loop and sensor figure the calibration claims, so ``force_experiment calibrate``
and the tests can check that config/jhu_stage.yaml still means what its comments say.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from force_control.config import DEFAULTS
from force_control.core.laws import LawParams
from force_control.core.metrics import steady_window, step_metrics
from force_control.core.reference import ReferenceParams
from sim_stage.models.plant import Plant, motor_force
from sim_stage.models.plant_params import PlantParams
from sim_stage.offline import simulate
from sim_stage.scenario import Scenario, Trajectories
from sim_stage.stage_config import StageConfig

PAPER_VELOCITY_ERROR_2HZ = 0.17
PAPER_VELOCITY_ERROR_0_5HZ_MAX = 0.05
PAPER_VELOCITY_SWING_2HZ_M_PER_S = 0.035
# "About" a figure read off the paper's plots: within this fraction of it (a plot with a few
# gridlines is read to about a tenth of the value). Claims and calibration judge alike.
PAPER_ABOUT_TOLERANCE = 0.1
PAPER_RESOLUTION_N = 64e-6
PAPER_STEP_ERROR_PCT_MAX = 0.3
PAPER_POSITION_BANDWIDTH_HZ = 20.0


def position_response(k_v_ns_per_m: float, mass_kg: float, k_p_per_s: float, frequency_hz: float) -> complex:
    """X / X_r at ``frequency_hz`` of the position servo: a (s + k_p) / (s^2 + a s + a k_p), a = k_v / m.

    A P position loop with velocity feed-forward around a first-order P velocity loop
    (sim_stage.models.plant), contact and friction neglected.
    """
    s = 2j * math.pi * frequency_hz
    a = k_v_ns_per_m / mass_kg
    return complex(a * (s + k_p_per_s) / (s * s + a * s + a * k_p_per_s))


def derived_position_gain_per_s(k_v_ns_per_m: float, mass_kg: float, bandwidth_hz: float) -> float:
    """The k_p (1/s) whose position servo is 3 dB down at ``bandwidth_hz`` (bisection).

    With k_p = 0 the servo is the velocity loop alone, 3 dB down at a / (2 pi); the gain at a
    frequency above that rises with k_p, so the k_p is unique where one exists.
    """
    target = 1.0 / math.sqrt(2.0)
    low, high = 0.0, 1e6
    if abs(position_response(k_v_ns_per_m, mass_kg, high, bandwidth_hz)) < target:
        msg = f'no position gain reaches {bandwidth_hz:g} Hz with k_v = {k_v_ns_per_m:g} N s/m and m = {mass_kg:g} kg'
        raise ValueError(msg)
    for _ in range(200):
        middle = 0.5 * (low + high)
        if abs(position_response(k_v_ns_per_m, mass_kg, middle, bandwidth_hz)) < target:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def derived_mass_kg(k_v_ns_per_m: float, frequency_hz: float, relative_error: float) -> float:
    """Mass (kg) for which a P velocity loop k_v/(m s + k_v) has |e/r| = relative_error at f.

    |e/r| = w / sqrt(w^2 + a^2) with a = k_v / m, so a = w sqrt(1/e^2 - 1).
    """
    w = 2.0 * math.pi * frequency_hz
    return k_v_ns_per_m / (w * math.sqrt(1.0 / relative_error**2 - 1.0))


@dataclass(frozen=True)
class Figure:
    """One calibration figure: the paper's claim, the model's value, and whether it holds.

    ``fit``: the model's value was set from this very figure (the mass from the 2 Hz velocity
    error, the force limit from the saturation the paper reports, ...), so meeting it checks
    the derivation, not the model: it is a "fit", not a result. The others are independent
    checks of the calibrated model."""

    name: str
    paper: str
    model: float
    unit: str
    holds: bool | None  # None: reported for information, not a calibration target
    fit: bool = False

    @property
    def verdict(self) -> str:
        """'fit' (set from this figure, and still meeting it; 'NOT fit' if not), 'holds' or 'not
        reproduced' (an independent check, against the paper's statement), 'info'."""
        if self.holds is None:
            return 'info'
        if self.fit:
            return 'fit' if self.holds else 'NOT fit'
        return 'holds' if self.holds else 'not reproduced'


def inner_loop_velocity_error(stage: StageConfig, frequency_hz: float, amplitude_m_per_s: float) -> float:
    """Peak |v_n - u_n-1| / amplitude of the servo tracking a sampled sinusoidal command.

    The stage starts pressing with 0.3 N, as in the sine test; the error is taken over the
    second half of 10 s, where the start-up transient has gone. v_n is compared with u_n-1,
    the command the servo was holding while it reached v_n, so that the figure measures the
    servo (what the first-order mass derivation assumes) and not the one-sample offset of a
    log; against u_n the figures rise by about w dt (0.3 % at 0.5 Hz, 1.2 % at 2 Hz).
    """
    start = stage.plant.surface_position_m + 0.3 / stage.plant.stiffness_n_per_m
    plant = Plant(replace(stage.plant, initial_position_m=start), stage.dt_s)
    steps = round(10.0 / stage.dt_s)
    command = amplitude_m_per_s * np.sin(2 * math.pi * frequency_hz * np.arange(steps) * stage.dt_s)
    # A position servo is sent the command integrated over each period, as the controller's
    # position interface does (force_control.core.command): set-point n is reached at t_n+1.
    setpoints = start + np.cumsum(command) * stage.dt_s
    sent = setpoints if stage.plant.servo_interface == 'position' else command
    velocity = np.empty(steps)
    for n in range(steps):
        velocity[n] = plant.velocity_m_per_s
        plant.step(float(sent[n]))
    half = steps // 2
    return float(np.max(np.abs(velocity[half:] - command[half - 1 : -1])) / amplitude_m_per_s)


def position_servo_gain(stage: StageConfig, frequency_hz: float, amplitude_m: float = 1e-4) -> float:
    """|X / X_r| of the simulated position servo at ``frequency_hz``: a sine of set-points,
    the response fitted over the whole periods of the second half of 4 s (friction included)."""
    start = stage.plant.surface_position_m - 0.01  # off the surface: the servo alone
    plant = Plant(replace(stage.plant, servo_interface='position', initial_position_m=start), stage.dt_s)
    steps = round(4.0 / stage.dt_s)
    t = np.arange(steps) * stage.dt_s
    w = 2 * math.pi * frequency_hz
    setpoints = start + amplitude_m * np.sin(w * (t + stage.dt_s))  # set-point n is for t_n+1
    position = np.empty(steps)
    for n in range(steps):
        position[n] = plant.position_m
        plant.step(float(setpoints[n]))
    periods = math.floor(frequency_hz * 2.0)
    window = slice(steps - round(periods / frequency_hz / stage.dt_s), steps)
    basis = np.stack([np.sin(w * t[window]), np.cos(w * t[window]), np.ones(t[window].size)], axis=1)
    (sine, cosine, _), *_ = np.linalg.lstsq(basis, position[window], rcond=None)
    return float(math.hypot(sine, cosine) / amplitude_m)


def _command_swing(tr: Trajectories, row: int, ref: ReferenceParams) -> float:
    """Peak |xd_dot| over the steady window of a sine run (m/s)."""
    return float(np.max(np.abs(tr.command_m_per_s[row][steady_window(tr.time_s, ref)])))


def _saturated(tr: Trajectories, row: int, stage: StageConfig) -> bool:
    p = stage.plant.to_array()
    for v, u in zip(tr.velocity_m_per_s[row], tr.command_m_per_s[row], strict=True):
        if motor_force(p, float(v), 0.0, float(u))[1] != 0.0:
            return True
    return False


def calibration_figures(stage: StageConfig) -> list[Figure]:
    """Simulate the paper's inner-loop checks on ``stage`` and report each figure."""
    plant = stage.plant
    gamma = 1.0 / plant.stiffness_n_per_m
    ttc = replace(DEFAULTS.law, controller='ttc', k_f=0.5, gamma=gamma, gamma_hat_initial=gamma)
    sine_2hz = replace(DEFAULTS.reference, type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=2.0)
    step_ref = replace(DEFAULTS.reference, type='step', offset_n=0.0, amplitude_n=0.5, start_time_s=0.5)

    def case(law: LawParams, reference: ReferenceParams, plant: PlantParams) -> Scenario:
        return Scenario(
            law=law, reference=reference, plant=plant, sensor=stage.sensor, duration_s=10.0, dt_s=stage.dt_s
        )

    preloaded = replace(plant, initial_position_m=plant.surface_position_m + 0.3 * gamma)
    tr = simulate(
        [
            case(ttc, sine_2hz, preloaded),
            case(replace(ttc, controller='spr', k_f=0.5), step_ref, plant),
            case(replace(ttc, controller='spr', k_f=0.2), step_ref, plant),
        ]
    )
    # The velocity the TTC feed-forward asks for on the sine test: gamma A w.
    error_05 = inner_loop_velocity_error(stage, 0.5, gamma * 0.2 * 2 * math.pi * 0.5)
    error_2 = inner_loop_velocity_error(stage, 2.0, gamma * 0.2 * 2 * math.pi * 2.0)
    swing_2 = _command_swing(tr, 0, sine_2hz)
    step = step_metrics(tr.time_s, tr.measured_n[1], step_ref)
    saturated_05, saturated_02 = _saturated(tr, 1, stage), _saturated(tr, 2, stage)
    bandwidth_hz = plant.k_v_ns_per_m / plant.mass_kg / (2.0 * math.pi)
    mass = derived_mass_kg(plant.k_v_ns_per_m, 2.0, PAPER_VELOCITY_ERROR_2HZ)
    k_p = derived_position_gain_per_s(plant.k_v_ns_per_m, plant.mass_kg, PAPER_POSITION_BANDWIDTH_HZ)
    position_stage = replace(stage, plant=replace(plant, servo_interface='position'))
    position_gain_20 = position_servo_gain(stage, PAPER_POSITION_BANDWIDTH_HZ)
    position_error_05 = inner_loop_velocity_error(position_stage, 0.5, gamma * 0.2 * 2 * math.pi * 0.5)
    position_error_2 = inner_loop_velocity_error(position_stage, 2.0, gamma * 0.2 * 2 * math.pi * 2.0)
    return [
        Figure(
            'mass derived from the 2 Hz velocity error',
            f'm = k_v/a = {mass:.1f} kg',
            plant.mass_kg,
            'kg',
            abs(plant.mass_kg - mass) <= 0.01 * mass,
            fit=True,
        ),
        Figure(
            'servo velocity error at 0.5 Hz',
            'below +-5 %',
            error_05 * 100,
            '%',
            error_05 < PAPER_VELOCITY_ERROR_0_5HZ_MAX,
        ),
        Figure(
            'servo velocity error at 2 Hz',
            'peaks near +-17 %',
            error_2 * 100,
            '%',
            abs(error_2 - PAPER_VELOCITY_ERROR_2HZ) <= 0.02,
            fit=True,
        ),
        Figure(
            'velocity reference swing at 2 Hz (TTC, k_f 0.5)',
            'about +-0.035 m/s',
            swing_2,
            'm/s',
            abs(swing_2 - PAPER_VELOCITY_SWING_2HZ_M_PER_S) <= PAPER_ABOUT_TOLERANCE * PAPER_VELOCITY_SWING_2HZ_M_PER_S,
        ),
        Figure(
            'sensor resolution',
            '64 uN (16 bit, +-2 N)',
            stage.sensor.resolution_n * 1e6,
            'uN',
            abs(stage.sensor.resolution_n - PAPER_RESOLUTION_N) <= 0.1 * PAPER_RESOLUTION_N,
            fit=True,
        ),
        Figure(
            'steady error of the 0.5 N step at k_f 0.5',
            'below 0.3 %',
            step.steady_error_pct,
            '%',
            step.steady_error_pct < PAPER_STEP_ERROR_PCT_MAX,
        ),
        Figure(
            'motor saturates in the 0.5 N step at k_f 0.5',
            'yes (torque-velocity limit)',
            float(saturated_05),
            'bool',
            saturated_05,
            fit=True,
        ),
        Figure(
            '... but not at k_f 0.2', 'not reported (implied)', float(saturated_02), 'bool', not saturated_02, fit=True
        ),
        Figure(
            'position gain from the 20 Hz position bandwidth',
            f'k_p = {k_p:.2f} 1/s (closed form, 3 dB at 20 Hz)',
            plant.k_p_per_s,
            '1/s',
            abs(plant.k_p_per_s - k_p) <= 0.01 * k_p,
            fit=True,
        ),
        Figure(
            'position servo gain at 20 Hz (simulated)',
            f'about 20 Hz closed-loop position bandwidth: {1 / math.sqrt(2):.3f}',
            position_gain_20,
            'ratio',
            abs(position_gain_20 - 1 / math.sqrt(2)) <= 0.05,
        ),
        Figure(
            'position servo velocity error at 0.5 Hz',
            'not reported (velocity loop: below +-5 %)',
            position_error_05 * 100,
            '%',
            None,
        ),
        Figure(
            'position servo velocity error at 2 Hz',
            'not reported (velocity loop: near +-17 %)',
            position_error_2 * 100,
            '%',
            None,
        ),
        Figure(
            'velocity-loop bandwidth k_v/(2 pi m)',
            f"position bandwidth about {PAPER_POSITION_BANDWIDTH_HZ:g} Hz (the position servo's; see above)",
            bandwidth_hz,
            'Hz',
            None,
        ),
    ]

"""The simulated axis: a rigid mass behind a velocity servo, pressing on a linear spring.

Model (SI units throughout; +x moves into the surface)::

    m x'' = tau - f_contact - f_friction          (f_contact dropped if not backdrivable)
    tau   = k_v (u - x')                 P loop   (the paper's experiment)
          = k_v (u - x') + k_i z, z' = u - x'   PI loop (conditional-integration anti-windup)
    x'    = u                            exact loop (a model-based servo that tracks exactly)
    f_contact = k(t) max(0, x - x_e)     unilateral spring, k from a schedule in time

The servo takes a velocity command (``servo_interface: velocity``: u is the command) or a
position command (``position``: a P position loop with velocity feed-forward around the same
velocity loop). A position command r_n held over [t_n, t_n+1] is reached along a ramp from the
previous one, as a servo interpolates its set-points::

    x_r(t) = r_n-1 + v_ff (t - t_n),   v_ff = (r_n - r_n-1) / dt
    u      = v_ff + k_p (x_r(t) - x)

so the closed-loop position response is a (s + k_p) / (s^2 + a s + a k_p) with a = k_v / m
(P velocity loop, contact and friction neglected); the stage's k_p is calibrated to the
paper's position bandwidth (sim_stage.calibration).

The motor force is limited by a torque-speed line: up to ``force_limit_n`` at rest, falling
linearly to zero at ``no_load_speed_m_per_s`` in the direction of motion. The servo clips the
velocity command to ``command_limit_m_per_s``. Friction is Coulomb + viscous + Stribeck
stiction with Karnopp stick-slip: the axis sticks while the non-friction force stays within
the break-away force ``stiction_n``.

Integration: each control period dt is split into ``substeps`` equal steps of classical
fourth-order Runge-Kutta with the command held constant (zero-order hold, as the real servo
sees it). Stick-slip is an event: a step that starts at rest, or during which the velocity
crosses zero, is checked against the break-away force and, if it cannot break away, ends at
rest. Without friction the method is fourth order (error ~ (dt/substeps)^4); with friction the
events make it first order near velocity reversals. The tests measure both.

The maths are numba kernels over float64 arrays (see force_control.core.jit), shared by the
single-step ``Plant`` and the vectorised offline simulator; the parameters and the layouts of
the vectors they work on are in sim_stage.models.plant_params.
"""

from __future__ import annotations

import math

from force_control.core.jit import kernel
from force_control.errors import ParamsError
from sim_stage.models.plant_params import (
    LOOP_EXACT,
    LOOP_PI,
    P_BACKDRIVABLE,
    P_COMMAND_LIMIT,
    P_COULOMB,
    P_FORCE_LIMIT,
    P_KI,
    P_KP,
    P_KV,
    P_LOOP,
    P_MASS,
    P_NO_LOAD_SPEED,
    P_SERVO,
    P_STICK_VELOCITY,
    P_STICTION,
    P_STRIBECK_VELOCITY,
    P_SUBSTEPS,
    P_SURFACE,
    P_VISCOUS,
    S_FEEDFORWARD,
    S_INTEGRAL,
    S_POSITION,
    S_SETPOINT,
    S_VELOCITY,
    SERVO_POSITION,
    FloatArray,
    PlantParams,
)


@kernel
def contact_force(p: FloatArray, position_m: float, stiffness_n_per_m: float) -> float:
    """Force of the unilateral spring (N, >= 0) at ``position_m``."""
    penetration = position_m - p[P_SURFACE]
    if penetration > 0.0:
        return float(stiffness_n_per_m * penetration)
    return 0.0


@kernel
def motor_force(p: FloatArray, velocity: float, integral: float, command: float) -> tuple[float, float]:
    """Servo force (N) after the torque-speed limit, and +1/-1/0 for saturated high/low/not.

    ``integral`` is the PI state z (m); it is ignored by the P loop.
    """
    error = command - velocity
    tau = p[P_KV] * error
    if p[P_LOOP] == LOOP_PI:
        tau += p[P_KI] * integral
    limit = p[P_FORCE_LIMIT]
    derated = limit * max(0.0, 1.0 - abs(velocity) / p[P_NO_LOAD_SPEED])
    high = derated if velocity >= 0.0 else limit
    low = -limit if velocity >= 0.0 else -derated
    if tau > high:
        return high, 1.0
    if tau < low:
        return low, -1.0
    return tau, 0.0


@kernel
def _external_force(p: FloatArray, position: float, stiffness: float) -> float:
    """The contact force as the dynamics see it (zero if the drive is not backdrivable)."""
    if p[P_BACKDRIVABLE] > 0.5:
        return contact_force(p, position, stiffness)
    return 0.0


@kernel
def _slip_friction(p: FloatArray, velocity: float, applied: float) -> float:
    """Kinetic friction (N) opposing motion: Coulomb + Stribeck stiction + viscous."""
    speed = abs(velocity)
    if speed > p[P_STICK_VELOCITY]:
        direction = 1.0 if velocity > 0.0 else -1.0
    else:
        direction = 1.0 if applied > 0.0 else -1.0 if applied < 0.0 else 0.0
    ratio = velocity / p[P_STRIBECK_VELOCITY]
    level = p[P_COULOMB] + (p[P_STICTION] - p[P_COULOMB]) * math.exp(-ratio * ratio)
    return float(direction * level + p[P_VISCOUS] * velocity)


@kernel
def _derivatives(
    p: FloatArray,
    position: float,
    velocity: float,
    integral: float,
    command: float,
    stiffness: float,
) -> tuple[float, float, float]:
    """(x', v', z') of the servoed mass under the held command."""
    tau, saturated = motor_force(p, velocity, integral, command)
    applied = tau - _external_force(p, position, stiffness)
    acceleration = (applied - _slip_friction(p, velocity, applied)) / p[P_MASS]
    error = command - velocity
    # Conditional integration: stop winding up while the motor is saturated the same way.
    integral_rate = 0.0 if saturated * error > 0.0 else error
    return velocity, acceleration, integral_rate


@kernel
def _can_stick(p: FloatArray, s: FloatArray, command: float, stiffness: float) -> bool:
    """True if the axis, at rest at its position, cannot break away under ``command``."""
    tau, _ = motor_force(p, 0.0, s[S_INTEGRAL], command)
    applied = tau - _external_force(p, s[S_POSITION], stiffness)
    return bool(abs(applied) <= p[P_STICTION])


@kernel
def _servo_at(p: FloatArray, s: FloatArray, left_s: float, position_m: float) -> float:
    """The velocity the servo asks of its velocity loop (m/s), ``left_s`` before the period ends.

    Velocity servo: the held command (S_FEEDFORWARD). Position servo: the feed-forward plus
    k_p times the error to the set-point ramp, which reaches the set-point at the period's
    end (see the module docstring). Clipped to the command limit either way.
    """
    u = s[S_FEEDFORWARD]
    if p[P_SERVO] == SERVO_POSITION:
        ramp = s[S_SETPOINT] - s[S_FEEDFORWARD] * left_s
        u += p[P_KP] * (ramp - position_m)
    limit = p[P_COMMAND_LIMIT]
    return float(min(max(u, -limit), limit))


@kernel
def servo_reference_now(p: FloatArray, s: FloatArray) -> float:
    """The velocity (m/s) the servo asks of its velocity loop in state ``s``, at the end of the
    period of its held command: the held velocity, or a position servo's feed-forward plus its
    correction toward the set-point."""
    return _servo_at(p, s, 0.0, s[S_POSITION])


@kernel
def motor_force_now(p: FloatArray, s: FloatArray) -> float:
    """The servo's force (N) in state ``s`` under its held command (0 for the exact loop)."""
    if p[P_LOOP] == LOOP_EXACT:
        return 0.0
    return float(motor_force(p, s[S_VELOCITY], s[S_INTEGRAL], servo_reference_now(p, s))[0])


@kernel
def plant_observe(p: FloatArray, s: FloatArray, stiffness_n_per_m: float) -> tuple[float, float, float, float, float]:
    """What a sample shows of state ``s``: the true contact force (N), the position (m), the
    velocity (m/s), the servo's force (N) and its velocity reference (m/s): one call a sample."""
    return (
        contact_force(p, s[S_POSITION], stiffness_n_per_m),
        s[S_POSITION],
        s[S_VELOCITY],
        motor_force_now(p, s),
        servo_reference_now(p, s),
    )


@kernel
def plant_step(p: FloatArray, s: FloatArray, command: float, stiffness_n_per_m: float, dt_s: float) -> None:
    """Advance the state ``s`` in place by ``dt_s`` under a held command.

    ``command``: m/s for a velocity servo, the position set-point (m) for a position servo.
    """
    if p[P_SERVO] == SERVO_POSITION:
        s[S_FEEDFORWARD] = (command - s[S_SETPOINT]) / dt_s
        s[S_SETPOINT] = command
    else:
        s[S_FEEDFORWARD] = command
    substeps = int(p[P_SUBSTEPS])
    h = dt_s / substeps
    k = stiffness_n_per_m
    for j in range(substeps):
        # The ramp reaches the set-point at the end of the period: dt - t before it.
        left = dt_s - j * h
        x = s[S_POSITION]
        v = s[S_VELOCITY]
        z = s[S_INTEGRAL]
        u0 = _servo_at(p, s, left, x)
        if p[P_LOOP] == LOOP_EXACT:
            if p[P_SERVO] == SERVO_POSITION:
                x1 = u0
                x2 = _servo_at(p, s, left - 0.5 * h, x + 0.5 * h * x1)
                x3 = _servo_at(p, s, left - 0.5 * h, x + 0.5 * h * x2)
                x4 = _servo_at(p, s, left - h, x + h * x3)
                s[S_POSITION] = x + h * (x1 + 2.0 * x2 + 2.0 * x3 + x4) / 6.0
                s[S_VELOCITY] = _servo_at(p, s, left - h, s[S_POSITION])
            else:
                s[S_POSITION] = x + u0 * h
                s[S_VELOCITY] = u0
            continue
        if abs(v) <= p[P_STICK_VELOCITY] and _can_stick(p, s, u0, k):
            s[S_VELOCITY] = 0.0
            saturated = motor_force(p, 0.0, z, u0)[1]
            if not saturated * u0 > 0.0:
                s[S_INTEGRAL] = z + h * u0
            continue
        x1, v1, z1 = _derivatives(p, x, v, z, u0, k)
        xa = x + 0.5 * h * x1
        x2, v2, z2 = _derivatives(p, xa, v + 0.5 * h * v1, z + 0.5 * h * z1, _servo_at(p, s, left - 0.5 * h, xa), k)
        xb = x + 0.5 * h * x2
        x3, v3, z3 = _derivatives(p, xb, v + 0.5 * h * v2, z + 0.5 * h * z2, _servo_at(p, s, left - 0.5 * h, xb), k)
        xc = x + h * x3
        x4, v4, z4 = _derivatives(p, xc, v + h * v3, z + h * z3, _servo_at(p, s, left - h, xc), k)
        s[S_POSITION] = x + h * (x1 + 2.0 * x2 + 2.0 * x3 + x4) / 6.0
        v_new = v + h * (v1 + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
        s[S_INTEGRAL] = z + h * (z1 + 2.0 * z2 + 2.0 * z3 + z4) / 6.0
        # A velocity reversal inside the step is a stick event if the axis cannot break away.
        if v_new * v < 0.0 and _can_stick(p, s, _servo_at(p, s, left - h, s[S_POSITION]), k):
            v_new = 0.0
        s[S_VELOCITY] = v_new


class Plant:
    """One simulated axis advanced in fixed steps of ``dt_s`` (simulated time t = n dt)."""

    def __init__(self, params: PlantParams, dt_s: float = 1e-3) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            msg = f'dt_s = {dt_s!r} must be a finite number > 0'
            raise ParamsError(msg)
        self.dt_s = dt_s
        self.params = params
        self._p = params.to_array()
        self._s = params.initial_state()
        self.steps = 0

    def reset(self) -> None:
        """Back to the initial state at t = 0."""
        self._s = self.params.initial_state()
        self.steps = 0

    def set_params(self, params: PlantParams) -> None:
        """Swap in new parameters without touching the state (live changes, e.g. stiffness)."""
        self.params = params
        self._p = params.to_array()

    @property
    def time_s(self) -> float:
        """Simulated time of the current state (s)."""
        return self.steps * self.dt_s

    @property
    def position_m(self) -> float:
        return float(self._s[S_POSITION])

    @property
    def velocity_m_per_s(self) -> float:
        return float(self._s[S_VELOCITY])

    def stiffness_n_per_m(self) -> float:
        """Environment stiffness now (N/m)."""
        if not self.params.stiffness_schedule:  # the usual case, twice per step: skip NumPy
            return self.params.stiffness_n_per_m
        return float(self.params.stiffness_at(self.time_s))

    def contact_force_n(self) -> float:
        """True contact force now (N)."""
        return float(contact_force(self._p, self._s[S_POSITION], self.stiffness_n_per_m()))

    @property
    def setpoint_m(self) -> float:
        """The position servo's set-point (m): where it holds without a new command."""
        return float(self._s[S_SETPOINT])

    def rest_command(self) -> float:
        """The command that brings the servo to rest: zero velocity, or hold the set-point (m)."""
        return self.setpoint_m if self.params.servo_interface == 'position' else 0.0

    def observe(self) -> tuple[float, float, float, float, float, float]:
        """What a sample shows now: the true contact force, position, velocity, servo force and
        velocity reference (plant_observe, one call), and the stiffness."""
        stiffness = self.stiffness_n_per_m()
        return (*plant_observe(self._p, self._s, stiffness), stiffness)

    def step(self, command: float) -> None:
        """Hold ``command`` (m/s, or m for a position servo) for one period and advance to t + dt."""
        plant_step(self._p, self._s, float(command), self.stiffness_n_per_m(), self.dt_s)
        self.steps += 1

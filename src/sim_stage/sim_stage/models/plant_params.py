"""The simulated axis's parameters and the float64 layouts its kernels read and write.

``PlantParams`` holds the physical and structural parameters of the axis (SI units) and packs
them into the flat parameter vector the numba kernels of sim_stage.models.plant take; the
``P_*`` and ``S_*`` constants name the slots of that vector and of the state vector,
``check_plant`` holds the cross checks of the values, and ``schedule_from_flat`` turns the ROS
parameter form of a stiffness schedule into pairs.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.errors import ParamsError

FloatArray = npt.NDArray[np.float64]

INNER_LOOPS = ('p', 'pi', 'exact')
LOOP_P, LOOP_PI, LOOP_EXACT = 0, 1, 2
SERVO_INTERFACES = ('velocity', 'position')
SERVO_VELOCITY, SERVO_POSITION = 0, 1

# Layout of the float64 parameter vector handed to the kernels.
P_MASS = 0
P_LOOP = 1
P_KV = 2
P_KI = 3
P_FORCE_LIMIT = 4
P_NO_LOAD_SPEED = 5
P_COMMAND_LIMIT = 6
P_COULOMB = 7
P_STICTION = 8
P_STRIBECK_VELOCITY = 9
P_VISCOUS = 10
P_STICK_VELOCITY = 11
P_SURFACE = 12
P_BACKDRIVABLE = 13
P_SUBSTEPS = 14
P_SERVO = 15
P_KP = 16
N_PARAMS = 17

# Layout of the float64 state vector: position, velocity, PI integral of velocity error; the
# position servo's last set-point and its feed-forward velocity.
S_POSITION = 0
S_VELOCITY = 1
S_INTEGRAL = 2
S_SETPOINT = 3
S_FEEDFORWARD = 4
N_STATE = 5


@dataclass(frozen=True)
class PlantParams:
    """Physical and structural parameters of the axis (SI units).

    No defaults and no checks here: the sim_stage table (sim_stage.params) holds each one's
    default, bounds and unit; its cross checks are :func:`check_plant`, which the table
    (sim_stage.stage_config) runs."""

    mass_kg: float
    inner_loop: str
    k_v_ns_per_m: float
    k_i_n_per_m: float
    force_limit_n: float
    no_load_speed_m_per_s: float
    command_limit_m_per_s: float
    coulomb_n: float
    stiction_n: float
    stribeck_velocity_m_per_s: float
    viscous_ns_per_m: float
    stick_velocity_m_per_s: float
    surface_position_m: float
    stiffness_n_per_m: float
    stiffness_schedule: tuple[tuple[float, float], ...]
    backdrivable: bool
    substeps: int
    initial_position_m: float
    servo_interface: str
    k_p_per_s: float  # position loop gain (position servo), 1/s
    initial_velocity_m_per_s: float = 0.0  # no row sets it: the stage starts at rest

    def to_array(self) -> FloatArray:
        """The parameter vector in the kernels' layout."""
        p = np.zeros(N_PARAMS)
        p[P_MASS] = self.mass_kg
        p[P_LOOP] = INNER_LOOPS.index(self.inner_loop)
        p[P_KV] = self.k_v_ns_per_m
        p[P_KI] = self.k_i_n_per_m
        p[P_FORCE_LIMIT] = self.force_limit_n
        p[P_NO_LOAD_SPEED] = self.no_load_speed_m_per_s
        p[P_COMMAND_LIMIT] = self.command_limit_m_per_s
        p[P_COULOMB] = self.coulomb_n
        p[P_STICTION] = self.stiction_n
        p[P_STRIBECK_VELOCITY] = self.stribeck_velocity_m_per_s
        p[P_VISCOUS] = self.viscous_ns_per_m
        p[P_STICK_VELOCITY] = self.stick_velocity_m_per_s
        p[P_SURFACE] = self.surface_position_m
        p[P_BACKDRIVABLE] = 1.0 if self.backdrivable else 0.0
        p[P_SUBSTEPS] = self.substeps
        p[P_SERVO] = SERVO_INTERFACES.index(self.servo_interface)
        p[P_KP] = self.k_p_per_s
        return p

    def initial_state(self) -> FloatArray:
        """The state vector at t = 0."""
        s = np.zeros(N_STATE)
        s[S_POSITION] = self.initial_position_m
        s[S_VELOCITY] = self.initial_velocity_m_per_s
        s[S_SETPOINT] = self.initial_position_m  # a position servo holds where it starts
        return s

    def stiffness_at(self, time_s: npt.ArrayLike) -> FloatArray:
        """Environment stiffness (N/m) at ``time_s``: the schedule's last entry at or before t."""
        t = np.asarray(time_s, dtype=np.float64)
        k = np.full(t.shape, self.stiffness_n_per_m)
        for start_s, stiffness in self.stiffness_schedule:
            k = np.where(t >= start_s, stiffness, k)
        return k


def check_plant(plant: PlantParams) -> None:
    """The plant's cross checks (each value's own bounds are its row's): ParamsError naming the value."""
    if plant.stiction_n < plant.coulomb_n:
        msg = f'stiction_n = {plant.stiction_n!r} must be >= coulomb_n = {plant.coulomb_n!r}'
        raise ParamsError(msg)
    times = [t for t, _ in plant.stiffness_schedule]
    if any(b <= a for a, b in itertools.pairwise(times)):
        msg = f'stiffness_schedule times {times} must be strictly increasing'
        raise ParamsError(msg)
    if any(not (k >= 0 and math.isfinite(k)) for _, k in plant.stiffness_schedule):
        msg = f'stiffness_schedule {plant.stiffness_schedule} has a stiffness that is not >= 0'
        raise ParamsError(msg)


def schedule_from_flat(flat: Sequence[float]) -> tuple[tuple[float, float], ...]:
    """[t0, k0, t1, k1, ...] (the ROS parameter form) -> ((t0, k0), (t1, k1), ...)."""
    if len(flat) % 2:
        msg = f'stiffness_schedule {list(flat)} must hold pairs [time_s, stiffness_n_per_m, ...]'
        raise ParamsError(msg)
    return tuple((float(flat[i]), float(flat[i + 1])) for i in range(0, len(flat), 2))

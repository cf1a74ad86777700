"""The simulated arm as its node runs it, without ROS: MuJoCo stepped per sample, and its commands (pure).

``Arm.sample()`` measures sample n (the joints, the flange's wrench, the ground truth);
``Arm.advance(command)`` holds a command of the arm's ``interface`` over [t_n, t_n+1] and moves
to n + 1, as ``sim_stage.models.stage.Stage`` does for the axis, so the stage's real-time pacer
and lockstep stepper drive either.

The commands, one value per joint in the URDF's order (ros2_control's forward command
controllers), or a twist:

* ``joint_positions`` (rad): the set-point the joint servos hold at t_n+1; in between they move
  to it linearly from the last one (a driver's interpolation), with its rate fed forward as the
  velocity. A tick whose command is late (real time: the answer to the last sample has not come)
  continues the path instead (:meth:`Arm.coast`): the newest set-point there is, plus as many of
  the path's steps (the last two commands') as it is behind - as UR's driver extrapolates a
  missing set-point from the last two - up to ``extrapolate_ticks`` behind; further behind, the
  newest is taken with no velocity fed forward; of commands that come bunched, the newest counts
  (ros2_control's forward controllers keep the newest message). Holding a late set-point and
  jumping to the next one instead fed the catch-up forward as a velocity spike the tool followed
  and the plate could not: 9 N on a 10 N press for a command two ticks late
  (doc/performance.md).
* ``joint_velocities`` (rad/s): integrated over the period into the set-point, and fed forward.
* ``twist`` (m/s, rad/s: linear then angular, of tool0 in the base frame): the simulation's
  stand-in for MoveIt Servo, not a servo to use - joint velocities by the damped least-squares
  inverse of tool0's Jacobian, ``qd = J^T (J J^T + lambda^2 I)^-1 twist``, then as velocities.

Each set-point is kept inside the joints' position limits and each step's rate inside their
velocity limits (the URDF's): a command past one is clipped there and counted
(``limited_commands``), as a driver refuses to move a joint past its limits. A command that is
not finite, or of the wrong length, is refused by the node before it gets here.

The URDF must be an arm this simulates: a chain of as many joints as ``home_rad`` gives from
base_link through tool0 to tool_tip, read by pinocchio as the controller reads it (the velocity
limits come from there: MuJoCo does not keep them), no other moving joint, and tool0 and
tool_tip kept as MuJoCo bodies; anything else is a StageError saying what is missing.

Every quantity of a sample describes one instant: after the last substep of a period the model
is brought forward (``mj_forward``) at the new state, so the flange sensor, the bodies' poses
and the efforts are those of the published joint positions and velocities (``mj_step`` leaves
them at the state before its last substep: half a millisecond apart, tens of micrometres at the
tip of a moving arm).

The flange sensor publishes what the environment exerts on the tool in tool0: MuJoCo's sensor
gives what the flange exerts on the tool (the tool's weight and inertia and the contact), so the
published wrench is minus that, less the reading at the start pose, which holds only the tool's
weight (the tare a real cell is given at start); each of its six components then goes through
the stage's sensor model (bias, seeded noise, range, converter, dropouts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from force_control.core.chain import Chain, ChainError
from force_control.core.jit import kernel
from sim_stage.arm.description import BASE_LINK, TOOL_TIP
from sim_stage.arm.model import (
    ArmModelParams,
    Indices,
    build,
    contact_truth,
    flange_reading,
    spring_force_n,
    surface_contact,
)
from sim_stage.errors import StageError
from sim_stage.models.sensor import HISTORY_SIZE, SensorParams, SensorStreams, sensor_measure
from sim_stage.models.ticks import Ticked, Ticks

FloatArray = npt.NDArray[np.float64]

INTERFACES = ('joint_positions', 'joint_velocities', 'twist')
_BLOCK = 4096


@dataclass(frozen=True)
class ArmConfig:
    """The simulated arm: its URDF, physics, sample rate, command interface and flange sensor.

    No defaults here: the sim_arm table (sim_stage.arm.params) holds them."""

    urdf: str
    model: ArmModelParams
    rate_hz: float
    interface: str
    twist_damping: float  # lambda of the damped least squares (m, rad)
    extrapolate_ticks: int  # joint_positions: how far behind (ticks) a late command's path is continued
    force_sensor: SensorParams
    torque_sensor: SensorParams

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class ArmSample:
    """One sample of the arm (SI units; the wrench is NaN when the sample dropped out)."""

    index: int
    stamp_ns: int
    positions_rad: FloatArray
    velocities_rad_per_s: FloatArray
    efforts_n_m: FloatArray
    force_n: FloatArray  # the published wrench: the environment's force on the tool, in tool0
    torque_n_m: FloatArray
    true_force_n: FloatArray  # the same without the sensor model (the ground truth)
    true_torque_n_m: FloatArray
    spring_force_n: float  # the plate's spring, along its normal (positive: pushed in)
    tip_m: FloatArray  # the tool tip in the base frame
    # The contact in the base frame (sim_stage.arm.model.surface_contact): the surface's normal,
    # the normal force, the friction force and the point on the surface (NaN, 0 without one).
    contact: FloatArray

    @property
    def dropped(self) -> bool:
        return bool(np.isnan(self.force_n[0]))


@kernel
def measure_wrench(
    params: FloatArray, history: FloatArray, n: int, wrench: FloatArray, normals: FloatArray, out: FloatArray
) -> None:
    """The stage's sensor kernel on each of six components into ``out`` (one call, not six)."""
    for axis in range(6):  # never dropped here (uniform 1): the latency line takes every sample
        out[axis] = sensor_measure(params[axis], history[axis], n, wrench[axis], normals[axis], 1.0)


class WrenchSensor:
    """The stage's sensor model on each of a wrench's six components; a dropout drops all six.

    The force's components draw their noise from the force sensor's seed, the torque's from the
    torque sensor's, and the dropouts from the force sensor's (its ``dropout_probability``).
    """

    def __init__(self, force: SensorParams, torque: SensorParams) -> None:
        self._params = np.array([force.to_array()] * 3 + [torque.to_array()] * 3)
        self._dropout = force.dropout_probability
        self._streams = (SensorStreams(force.seed), SensorStreams(torque.seed))
        self._history = np.zeros((6, HISTORY_SIZE))
        self._normals = np.empty((0, 6))
        self._uniforms = np.empty(0)
        self.samples = 0

    def measure(self, wrench: FloatArray) -> FloatArray:
        """The six readings of this sample's true wrench (force N, torque N m); NaN if it dropped out."""
        index = self.samples % _BLOCK
        if index == 0:
            forces, self._uniforms = self._streams[0].draw(3 * _BLOCK)
            torques, _ = self._streams[1].draw(3 * _BLOCK)
            # Sample-major: one contiguous row of six normals per sample.
            self._normals = np.ascontiguousarray(
                np.concatenate([forces.reshape(3, _BLOCK), torques.reshape(3, _BLOCK)]).T
            )
        reading = np.empty(6)
        measure_wrench(self._params, self._history, self.samples, wrench, self._normals[index], reading)
        self.samples += 1
        if self._uniforms[index] < self._dropout:
            reading[:] = math.nan
        return reading


def _chain_of(config: ArmConfig) -> Chain:
    """The URDF's chain from base_link to tool_tip, read as the controller reads it (pinocchio),
    or StageError saying why it is not an arm this simulates."""
    try:
        chain = Chain(config.urdf, BASE_LINK, TOOL_TIP)
    except ChainError as exc:
        msg = f"the arm's URDF (robot_description_file) is not one sim_arm simulates: {exc}"
        raise StageError(msg) from None
    if len(chain.joint_names) != len(config.model.home_rad):
        msg = (
            f"the arm's URDF (robot_description_file) has {len(chain.joint_names)} joints from "
            f'{BASE_LINK!r} to {TOOL_TIP!r} ({", ".join(chain.joint_names)}); accepted: '
            f'{len(config.model.home_rad)}, one per home_rad'
        )
        raise StageError(msg)
    return chain


class Arm(Ticked):
    """The arm stepped at a fixed period; stamps are ``start_ns + n dt_ns``."""

    def __init__(self, config: ArmConfig, start_ns: int = 0) -> None:
        if config.interface not in INTERFACES:
            msg = f'interface {config.interface!r} is not one of {", ".join(INTERFACES)}'
            raise StageError(msg)
        self.config = config
        self.ticks = Ticks(round(config.dt_s * 1e9), start_ns)
        chain = _chain_of(config)
        self.model = build(config.urdf, config.model)
        self.data = mujoco.MjData(self.model)
        self.at = Indices.of(self.model)
        if self.at.joints != chain.joint_names:
            msg = (
                f"the arm's URDF moves joints {', '.join(self.at.joints)}, not only its chain's "
                f'({", ".join(chain.joint_names)}); accepted: a URDF of the arm alone'
            )
            raise StageError(msg)
        self.substeps = max(1, round(config.dt_s / config.model.timestep_s))
        home = np.array(config.model.home_rad, dtype=float)
        self.data.qpos[self.at.qpos] = home
        self.data.ctrl[self.at.position_actuators] = home
        mujoco.mj_forward(self.model, self.data)
        self._tare = flange_reading(self.data, self.at)
        # The contact's kernel compiled now, not at the first touch (a fresh cache: 0.1-1 s).
        contact_truth(np.eye(3).ravel(), np.zeros(3), 0.0, np.zeros(6), np.empty(10))
        limits = self.model.jnt_range[[self.model.joint(j).id for j in self.at.joints]]
        self.lower_rad, self.upper_rad = limits[:, 0].copy(), limits[:, 1].copy()
        self.velocity_limit_rad_per_s: FloatArray = chain.velocity_limit  # inf where the URDF gives none
        self.setpoint_rad = home.copy()
        self._resting = False  # the last tick was a rest
        # The commanded path: its newest set-point and the sample it answers, and the last two
        # that give its step a tick (worked out only on a late tick: not on every tick's path).
        self._path: tuple[FloatArray | None, int] = (None, -1)
        self._pair: tuple[FloatArray, int, FloatArray, int] | None = None
        self.coasted_ticks = 0
        self.limited_commands = 0
        self.steps = 0
        self.sensor = WrenchSensor(config.force_sensor, config.torque_sensor)
        self._jacobian = np.zeros((6, self.model.nv))
        # The hot path's views: slices where the slots are consecutive, as they are in this model.
        self._qpos, self._qvel = _slot(self.at.qpos), _slot(self.at.qvel)
        self._position, self._velocity = _slot(self.at.position_actuators), _slot(self.at.velocity_actuators)
        self._max_step = self.velocity_limit_rad_per_s * config.dt_s
        self._fractions = np.array([k / self.substeps for k in range(1, self.substeps + 1)])

    @property
    def index(self) -> int:
        """n: the index of the current state (and of the next sample)."""
        return self.steps

    @property
    def joints(self) -> tuple[str, ...]:
        return self.at.joints

    # -- sampling ---------------------------------------------------------------------------

    def true_wrench(self) -> FloatArray:
        """What the environment exerts on the tool now, in tool0 (N, N m): the tared flange reading, negated."""
        force, torque = flange_reading(self.data, self.at)
        return -np.concatenate([force - self._tare[0], torque - self._tare[1]])

    def sample(self) -> ArmSample:
        """Measure sample n (call once per n: it draws the sensor's random numbers)."""
        truth = self.true_wrench()
        reading = self.sensor.measure(truth)
        at, data = self.at, self.data
        efforts = data.actuator_force[self._position] + data.actuator_force[self._velocity]
        return ArmSample(
            self.index,
            self.stamp_ns(self.index),
            data.qpos[self._qpos].copy(),
            data.qvel[self._qvel].copy(),
            efforts,
            reading[:3],
            reading[3:],
            truth[:3],
            truth[3:],
            spring_force_n(self.model, data, at),
            data.xpos[at.tip].copy(),
            surface_contact(self.model, data),
        )

    def flange_rotation(self) -> FloatArray:
        """tool0's orientation in the base frame now (its columns: tool0's axes)."""
        rotation: FloatArray = self.data.xmat[self.at.flange].reshape(3, 3).copy()
        return rotation

    # -- commands ---------------------------------------------------------------------------

    def rest_command(self) -> FloatArray:
        """The command that holds the arm: its set-point (positions) or zero (velocities, twist)."""
        if self.config.interface == 'joint_positions':
            return self.setpoint_rad.copy()
        return np.zeros(6)

    def joint_velocities_for(self, twist: FloatArray) -> FloatArray:
        """The damped least-squares joint velocities for a twist of tool0 (linear, angular; base frame)."""
        at = self.at
        mujoco.mj_jacBody(self.model, self.data, self._jacobian[:3], self._jacobian[3:], at.flange)
        jacobian = self._jacobian[:, at.qvel]
        damping = self.config.twist_damping**2 * np.eye(6)
        rates: FloatArray = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping, twist)
        return rates

    def coast(self, command: FloatArray, behind: int) -> None:
        """Move to n + 1 on a tick whose command is late: ``command`` is the newest there is, the
        answer to the sample ``behind`` ticks before n. Joint positions continue the commanded
        path: the newest set-point plus ``behind`` of the path's steps, the step from the last
        two commands (never from the set-point's own steps, which would feed the extrapolation
        back into itself); further than ``extrapolate_ticks`` behind, the newest is taken with no
        velocity fed forward (a step that catches up is no speed the commander asked for).
        Velocities and twists hold ``command``, as a forward velocity controller does."""
        if self.config.interface != 'joint_positions':
            self.advance(command)
            return
        self._record(command, self.index - behind)
        if behind <= self.config.extrapolate_ticks:
            self._step(command + behind * self._path_step(), feed_forward=True)
            self.coasted_ticks += 1
        else:
            self._step(command, feed_forward=False)

    def _record(self, command: FloatArray, index: int) -> None:
        """``command`` is the set-point for sample ``index`` + 1: the path's step per tick is
        the last two commands' difference over the samples between them."""
        if command is self._path[0]:
            return
        previous, previous_index = self._path
        if previous is not None and index > previous_index:
            self._pair = (previous, previous_index, command, index)
        self._path = (command, index)

    def _path_step(self) -> FloatArray:
        """The commanded path's step a tick (rad): zero before two commands."""
        if self._pair is None:
            return np.zeros(len(self.setpoint_rad))
        previous, previous_index, command, index = self._pair
        step: FloatArray = (command - previous) / (index - previous_index)
        return step

    def rest(self) -> None:
        """Move to n + 1 holding the set-point (no commander): the next joint-position command's
        step, which catches up however long the rest was, is not fed forward."""
        self._step(self.rest_command(), feed_forward=False)
        self._resting = True

    def advance(self, command: FloatArray) -> None:
        """Hold ``command`` over [t_n, t_n+1] and move to n + 1 (see the module docstring)."""
        positions = self.config.interface == 'joint_positions'
        if positions:
            self._record(command, self.index)
        self._step(command, feed_forward=not (positions and self._resting))

    def _step(self, command: FloatArray, feed_forward: bool) -> None:
        """Move to n + 1 holding ``command``; ``feed_forward``: the set-point's rate is fed
        forward as the joints' velocity."""
        dt = self.config.dt_s
        values = np.asarray(command, dtype=float)
        if self.config.interface == 'joint_positions':
            target = values
        else:
            rates = self.joint_velocities_for(values) if self.config.interface == 'twist' else values
            target = self.setpoint_rad + rates * dt
        start = self.setpoint_rad
        step = (target.clip(self.lower_rad, self.upper_rad) - start).clip(-self._max_step, self._max_step)
        end = start + step
        if (end != target).any():
            self.limited_commands += 1
        data, model, ctrl, position = self.data, self.model, self.data.ctrl, self._position
        ctrl[self._velocity] = step / dt if feed_forward else 0.0
        # The driver's interpolation: the set-point moves linearly to the new one over the period.
        for setpoint in start + np.outer(self._fractions, step):
            ctrl[position] = setpoint
            mujoco.mj_step(model, data)
        # mj_step leaves the position-dependent quantities (poses, sensors) at the state before
        # its integration: bring them to the state the joints are now in (one instant a sample).
        mujoco.mj_forward(model, data)
        self.setpoint_rad = end
        self._resting = False
        self.steps += 1


def _slot(indices: npt.NDArray[np.int64]) -> slice | npt.NDArray[np.int64]:
    """``indices`` as a slice where they are consecutive (a view, not a fancy-index copy)."""
    first = int(indices[0]) if len(indices) else 0
    if np.array_equal(indices, np.arange(first, first + len(indices))):
        return slice(first, first + len(indices))
    return indices

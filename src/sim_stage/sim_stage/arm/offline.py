"""The arm's offline twin (pure): the simulated arm and the controller core in one process, no ROS.

``simulate_arm`` steps the same MuJoCo model (sim_stage.arm.arm.Arm) and the same
ControllerCore, with the same joint command (force_control.core.joint_command) on the same URDF,
as the lockstep graph of ``sim_arm`` and ``outer_force_controller`` does, sample for sample:

1. sample n, stamped as the node stamps it (the arm's ticks from 0);
2. its wrench's force projected on ``force_axis`` (the node's projection), the joints as its
   joint state carries them, the clock the sample's stamp (lockstep's /clock);
3. the core's answer, held by the arm over [t_n, t_n+1] - the joints' command, or the twist
   the controller's twist interface sends (along ``twist.axis`` in ``twist.frame_id``, turned
   into the base frame as sim_arm turns it);
4. a sample the sensor dropped is not answered: the arm steps under the command it holds, and
   the staleness watch runs at every sample time, as stepwise (sim_stage.stepwise) does for the axis;
5. with a ``path``, before each sample the target a task node streams for it (its pose and
   twist, arriving at the sample's time), from the sensor frame's pose at the first sample;
   with a ``stream`` (force_control.core.paths.PathStream, what ``pose_path`` runs), its target
   at its own rate, told the controller's state after each sample as pose_path is.

So a lockstep run and this one agree to the bit (src/sim_stage/test/test_arm_twin.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.chain import Chain
from force_control.core.command import project
from force_control.core.controller import ControllerConfig, ControllerCore
from force_control.core.joint_command import JointCommand
from force_control.core.motion import quaternion_of
from force_control.core.paths import PathStream
from force_control.protocol import STATE_FIELDS
from force_control.ros.wire import along
from sim_stage.arm.arm import INTERFACES, Arm, ArmConfig
from sim_stage.arm.command_input import flange_to_base
from sim_stage.errors import StageError

FloatArray = npt.NDArray[np.float64]
BASE_FRAME, FLANGE_FRAME = 'base_link', 'tool0'  # the frames sim_arm takes a twist in
# A task's path: (t since the first sample s, the sensor frame's start position and rotation) ->
# the target's position, rotation, linear and angular velocity, all in the base frame.
Path = Callable[[float, FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray, FloatArray]]


@dataclass(frozen=True)
class ArmRun:
    """One offline run, a row per sample (SI units; NaN rows where the sample dropped out)."""

    t_s: FloatArray
    states: FloatArray  # the controller's state rows (force_control.protocol.STATE_FIELDS)
    joints_rad: FloatArray  # the measured joints, (samples, joints)
    commands: FloatArray  # what the arm held over each step: its interface's values
    spring_force_n: FloatArray  # the plate's spring (the ground truth)
    true_force_n: FloatArray  # the environment's force on the tool in tool0, before the sensor
    tip_m: FloatArray  # the tool tip in the base frame
    limited_commands: int  # clipped at a joint limit by the arm
    # As the arm's topics carry them: the joint state's velocities and efforts (samples, joints),
    # the wrench sensor's reading (force N, torque N m in tool0; NaN where it dropped out), and
    # the true torque beside true_force_n.
    joint_velocities_rad_per_s: FloatArray
    joint_efforts_n_m: FloatArray
    wrench: FloatArray  # (samples, 6)
    true_torque_n_m: FloatArray
    # The contact, as ArmSample.contact (samples, 10): the surface's normal, the normal force,
    # the friction force, the point on the surface, in the base frame.
    contact: FloatArray
    # normal.tracking's estimate of the surface's normal after each sample (NaN rows without it).
    normal_estimate: FloatArray

    def field(self, name: str) -> FloatArray:
        """One column of the controller's state."""
        column: FloatArray = self.states[:, STATE_FIELDS.index(name)]
        return column


def simulate_arm(
    arm_config: ArmConfig,
    controller: ControllerConfig,
    duration_s: float,
    sensor_frame: str = FLANGE_FRAME,
    progress: Callable[[int, int], None] | None = None,
    path: Path | None = None,
    stream: PathStream | None = None,
) -> ArmRun:
    """The closed loop for ``duration_s`` (see the module docstring); ``sensor_frame``: the
    controller's ``sensor_frame_id``, the URDF frame its chain ends at; ``progress(n, steps)``
    every second of simulated time; ``path`` or ``stream``: the target streamed (joint interfaces)."""
    interface = controller.command.interface
    if interface != arm_config.interface:
        msg = (
            f"the controller's command_interface {interface!r} does not drive the arm's servo_interface "
            f'{arm_config.interface!r}; accepted: the same interface, one of {", ".join(INTERFACES)}'
        )
        raise StageError(msg)
    arm = Arm(arm_config)
    core = ControllerCore(controller)
    kinematic = controller.command.kinematic
    if (path is not None or stream is not None) and not kinematic:
        msg = (
            f"a path needs the arm's kinematics: a joint interface (joint_positions, joint_velocities) or "
            f'twist with twist.follow_targets, not {interface!r}'
        )
        raise StageError(msg)
    twist_in_flange = controller.command.twist_frame_id == FLANGE_FRAME
    if kinematic:
        chain = Chain(arm_config.urdf, controller.arm.base_frame, sensor_frame)
        core.attach(
            JointCommand(
                controller.arm,
                chain,
                interface,
                controller.force_axis,
                controller.command.max_lead_m,
                controller.period_s,
                controller.command.twist_frame_id == sensor_frame,
            )
        )
    if interface == 'twist' and controller.command.twist_frame_id not in (BASE_FRAME, FLANGE_FRAME):
        msg = f'twist.frame_id {controller.command.twist_frame_id!r}: sim_arm takes {BASE_FRAME!r} or {FLANGE_FRAME!r}'
        raise StageError(msg)
    steps = round(duration_s * arm_config.rate_hz)
    joints = len(arm.joints)
    states = np.full((steps, len(STATE_FIELDS)), math.nan)
    measured = np.empty((steps, joints))
    commands = np.empty((steps, 6 if interface == 'twist' else joints))
    spring, true_force, tip = np.empty(steps), np.empty((steps, 3)), np.empty((steps, 3))
    velocities, efforts = np.empty((steps, joints)), np.empty((steps, joints))
    wrench, true_torque = np.empty((steps, 6)), np.empty((steps, 3))
    contact = np.empty((steps, 10))
    normals = np.full((steps, 3), math.nan)
    held = arm.rest_command()
    second = round(arm_config.rate_hz)
    start: tuple[FloatArray, FloatArray] | None = None  # the sensor frame's pose at the first sample
    # The task node's own chain (it reads the URDF itself), from the base to the sensor frame.
    task_chain = Chain(arm_config.urdf, controller.arm.base_frame, sensor_frame) if stream is not None else None

    def twist(speed: float) -> FloatArray:
        """The twist interface's command as sim_arm takes it: along twist.axis, in the base frame."""
        linear = np.array(along(controller.command.twist_axis, speed))
        components = np.concatenate([linear, np.zeros(3)])
        return as_sent(components)

    def as_sent(components: FloatArray) -> FloatArray:
        """A twist as sim_arm takes it: turned into the base frame if it came in tool0's."""
        return flange_to_base(components, arm.flange_rotation()) if twist_in_flange else components

    for n in range(steps):
        sample = arm.sample()
        stamp = sample.stamp_ns
        measured[n] = sample.positions_rad
        spring[n], true_force[n], tip[n] = sample.spring_force_n, sample.true_force_n, sample.tip_m
        velocities[n], efforts[n] = sample.velocities_rad_per_s, sample.efforts_n_m
        wrench[n, :3], wrench[n, 3:], true_torque[n] = sample.force_n, sample.torque_n_m, sample.true_torque_n_m
        contact[n] = sample.contact
        if path is not None and core.motion is not None and core.joints is not None:
            if start is None:
                core.joints.chain.update(sample.positions_rad)
                start = (core.joints.chain.position.copy(), core.joints.chain.rotation.copy())
            position, rotation, linear, angular = path(stamp / 1e9, *start)
            core.motion.take_pose(stamp, BASE_FRAME, tuple(position), quaternion_of(rotation))
            core.motion.take_twist(stamp, BASE_FRAME, tuple(linear), tuple(angular))
        if stream is not None and task_chain is not None and core.motion is not None and stream.due(stamp):
            target = stream.tick(stamp, task_chain, sample.positions_rad)
            stream.notices.clear()
            if target is not None:
                position, rotation, linear = target
                core.motion.take_pose(stamp, BASE_FRAME, tuple(position), quaternion_of(rotation))
                core.motion.take_twist(stamp, BASE_FRAME, tuple(linear), (0.0, 0.0, 0.0))
        if not sample.dropped:
            reading = project(controller.force_axis, (sample.force_n[0], sample.force_n[1], sample.force_n[2]))
            force = sample.force_n if core.normal is not None else None
            answer = core.sample(stamp, reading, stamp, True, joints_rad=sample.positions_rad, force_n=force)
            if core.normal is not None and core.normal.normal is not None:
                normals[n] = core.normal.normal
            if answer is not None:
                if answer.state is not None:
                    states[n] = answer.state
                    if stream is not None:
                        stream.controller_row(stamp, answer.state)
                if answer.joints is None:
                    held = twist(answer.command)
                else:  # the joints', or (twist.follow_targets) the whole twist
                    held = as_sent(answer.joints) if interface == 'twist' else answer.joints
        core.watch(stamp, found_sample=not sample.dropped)
        if core.stop:
            # The stop's own command, which the node publishes the moment it latches.
            stopped = core.held_joints
            held = stopped if stopped is not None else twist(core.held_command)
        core.notices.clear()
        commands[n] = held
        arm.advance(held)
        if progress is not None and (n + 1) % second == 0:
            progress(n + 1, steps)

    times: FloatArray = np.arange(steps, dtype=np.int64) * arm.dt_ns / 1e9
    return ArmRun(
        times, states, measured, commands, spring, true_force, tip, arm.limited_commands,
        velocities, efforts, wrench, true_torque, contact, normals,
    )  # fmt: skip

"""The offline backend of the experiments: every case through the vectorised simulator at once.

Each case's stage and controller configuration is built exactly as the nodes build it
(``Experiment.configs``), the cases run in one batch of sim_stage.offline, and each run is laid
out as the controller's state topic would carry it (an arm experiment's cases run one by one
through the arm's offline twin, sim_stage.arm.offline, whose rows are the state topic's), so
that ``run_metrics`` gives the same numbers from it as from a bag of the node graph. This is
the one offline path: ``force_experiment run --backend offline``, ``force_experiment sweep``,
the report's comparison column and the paper tests all go through :func:`run_offline`. No ROS
imports.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from force_control.core.chain import Chain
from force_control.core.controller import ControllerConfig
from force_control.core.laws import CONTROLLERS
from force_control.core.paths import PathStream
from force_control.pose_path_params import PosePathConfig
from force_control.protocol import STATE_FIELDS
from force_control_bags.analysis import run_metrics
from force_control_bags.moving import moving_metrics
from force_control_bags.run import FIELD, RunData
from force_control_bags.series import series_columns
from sim_stage.arm.arm import ArmConfig
from sim_stage.arm.offline import FLANGE_FRAME, ArmRun, simulate_arm
from sim_stage.arm.params import NODE_NAME as ARM
from sim_stage.experiments.spec import Case, Experiment
from sim_stage.graph.spec import CONTROLLER
from sim_stage.offline import simulate
from sim_stage.scenario import Trajectories

FloatArray = npt.NDArray[np.float64]


def offline_run(tr: Trajectories, i: int, controller: Mapping[str, Any], reference: Any) -> RunData:
    """Scenario ``i`` of ``tr`` laid out as the controller's state topic would carry it, with
    the axis velocity as a bag's /joint_states gives it (along the law's axis)."""
    sc = tr.scenarios[i]
    state = np.zeros((tr.time_s.size, len(STATE_FIELDS)))
    state[:, FIELD['stamp_s']] = tr.time_s
    state[:, FIELD['t_s']] = tr.time_s
    state[:, FIELD['f_d_n']] = tr.desired_n[i]
    state[:, FIELD['fd_dot_n_per_s']] = tr.desired_rate_n_per_s[i]
    state[:, FIELD['f_n']] = tr.measured_n[i]
    state[:, FIELD['df_n']] = tr.measured_n[i] - tr.desired_n[i]
    state[:, FIELD['xd_dot_m_per_s']] = tr.command_m_per_s[i]
    state[:, FIELD['command']] = tr.arm_command[i]
    state[:, FIELD['gamma_hat_m_per_n']] = tr.gamma_hat[i]
    state[:, FIELD['mode']] = CONTROLLERS.index(sc.law.controller)
    state[:, FIELD['flags']] = tr.flags[i]
    state[:, FIELD['stop']] = tr.stop[i]
    velocity = sc.command.press_direction * tr.velocity_m_per_s[i]
    # The truth at the samples the controller answered, as a bag joins it on the state's rows.
    answered = np.where(np.isfinite(tr.measured_n[i]), 1.0, np.nan)
    truth = {
        'contact_force_n': tr.force_n[i] * answered,
        'position_m': tr.position_m[i] * answered,
        'velocity_m_per_s': tr.velocity_m_per_s[i] * answered,
        'velocity_reference_m_per_s': tr.velocity_reference_m_per_s[i] * answered,
        'stiffness_n_per_m': tr.stiffness_n_per_m[i] * answered,
    }
    return RunData(state, reference, {CONTROLLER: dict(controller)}, velocity, truth)


def offline_series(tr: Trajectories, i: int, run: RunData, force_axis: tuple[float, float, float]) -> dict[str, Any]:
    """Scenario ``i`` as ``force_bag export`` writes a bag of the same run: the samples the
    controller answered (not the dropped ones), the wrench and the joint state at each."""
    answered = np.isfinite(tr.measured_n[i])
    stamps = (np.arange(tr.time_s.size, dtype=np.int64) * tr.scenarios[i].dt_ns)[answered]
    reading = tr.measured_n[i][answered]
    zero = np.zeros_like(reading)
    wrench = {f'force_{a}': reading * c if c else zero for a, c in zip('xyz', force_axis, strict=True)}
    wrench |= {f'torque_{a}': zero for a in 'xyz'}
    joints = {
        'position': tr.position_m[i][answered, None],
        'velocity': tr.velocity_m_per_s[i][answered, None],
        'effort': tr.effort_n[i][answered, None],
    }
    interface = str(run.parameters[CONTROLLER]['command_interface'])
    truth = None if run.truth is None else {name: values[answered] for name, values in run.truth.items()}
    return series_columns(stamps, run.state[answered], interface, wrench, joints, truth)


def run_offline(
    experiment: Experiment, progress: Callable[[int, int, float], None] | None = None, series: bool = False
) -> tuple[list[Case], list[RunData], list[dict[str, Any]]]:
    """Every case through the vectorised simulator, in one batch; with ``series``, each case's
    time series as ``force_bag export`` writes them (else an empty list).

    ``progress(done_steps, total_steps, elapsed_s)`` is called as the batch advances.
    """
    cases = experiment.cases()
    if experiment.simulator == ARM:
        arm = [arm_run(experiment, case, progress) for case in cases]
        return cases, [run for run, _ in arm], [columns for _, columns in arm] if series else []
    scenarios, values, axes = [], [], []
    for case in cases:
        stage, controller = experiment.configs(case)
        scenarios.append(stage.scenario(controller, experiment.duration_s, case.name))
        recorded = {
            'controller': controller.law.controller,
            'k_f': controller.law.k_f,
            'command_interface': controller.command.interface,
        }
        values.append((recorded, controller.reference))
        axes.append(stage.force_axis)
    tr = simulate(scenarios, progress=progress)
    runs = [offline_run(tr, i, v, ref) for i, (v, ref) in enumerate(values)]
    return cases, runs, [offline_series(tr, i, run, axes[i]) for i, run in enumerate(runs)] if series else []


def arm_run(
    experiment: Experiment, case: Case, progress: Callable[[int, int, float], None] | None = None
) -> tuple[RunData, dict[str, Any]]:
    """One case of an arm experiment through the arm's offline twin: its controlled samples as
    the state topic carries them, and its time series as ``force_bag export`` writes a bag of
    it (:func:`arm_series`). The run has no truth (the stage's truth fields, a stiffness among
    them, are not the arm's: its compliance is the plate's in series with its servos'); the
    series has the arm's own."""
    arm, controller = experiment.arm_configs(case)
    began = time.monotonic()

    def tell(done: int, steps: int) -> None:
        if progress is not None:
            progress(done, steps, time.monotonic() - began)

    stream = None
    if experiment.task is not None:
        task = experiment.task_config(case)
        stream = task.stream()
    twin = simulate_arm(arm, controller, experiment.duration_s, progress=tell, stream=stream)
    controlled = np.isfinite(twin.states[:, FIELD['stamp_s']])
    recorded = {
        'controller': controller.law.controller,
        'k_f': controller.law.k_f,
        'command_interface': controller.command.interface,
    }
    measured = None if stream is None else moved(twin, stream, arm, controller)
    run = RunData(twin.states[controlled], controller.reference, {CONTROLLER: recorded}, measured=measured)
    return run, arm_series(twin, round(arm.dt_s * 1e9), controller.command.interface)


def moved(twin: ArmRun, stream: PathStream, arm: ArmConfig, controller: ControllerConfig) -> dict[str, Any]:
    """The moving figures of a twin's run along the stream's path (:func:`path_figures`)."""
    controlled = np.isfinite(twin.states[:, FIELD['stamp_s']])
    stamps = (np.arange(twin.t_s.size, dtype=np.int64) * round(arm.dt_s * 1e9))[controlled]
    return path_figures(
        stream, stamps, twin.states[controlled], twin.contact[controlled], twin.joints_rad[controlled],
        twin.normal_estimate[controlled], arm, controller,
    )  # fmt: skip


def path_figures(
    stream: PathStream,
    stamps_ns: npt.NDArray[np.int64],
    states: FloatArray,
    contact: FloatArray,
    joints_rad: FloatArray,
    normal_estimate: FloatArray,
    arm: ArmConfig,
    controller: ControllerConfig,
) -> dict[str, Any]:
    """The moving figures (force_control_bags.moving) of a run along the stream's path, from the
    sample the path began at to the one it was done at (or the run's end): none if it never
    began. The rows are the controlled samples, stamped ``stamps_ns``: the controller's
    ``states``, the arm's true ``contact`` (ArmSample.contact's columns), the measured joints
    and normal.tracking's estimate after each."""
    if stream.start is None or stream.began_ns is None:
        return {'moving_samples': 0}
    end = np.iinfo(np.int64).max if stream.done_ns is None else stream.done_ns
    rows = (stamps_ns >= stream.began_ns) & (stamps_ns < end)
    chain = Chain(arm.urdf, controller.arm.base_frame, FLANGE_FRAME)
    tool = np.empty((int(rows.sum()), 3))
    for i, q in enumerate(joints_rad[rows]):
        chain.update(q)
        tool[i] = chain.position
    p0, _, u, w = stream.start
    tracking = controller.normal.tracking
    return moving_metrics(
        states[rows, FIELD['df_n']],
        states[rows, FIELD['f_d_n']],
        contact[rows, 3],
        tool,
        arm.dt_s,
        stream.params,
        (p0, u, w),
        contact[rows, :3] if tracking else None,
        normal_estimate[rows] if tracking else None,
    )


def replayed_stream(
    task: PosePathConfig, urdf: str, stamps_ns: npt.NDArray[np.int64], states: FloatArray, joints_rad: FloatArray
) -> PathStream:
    """The stream ``pose_path`` ran, again, from what it was told: at each sample (stamped
    ``stamps_ns``, the controlled ones) the tick if one was due, from the sample's joints, then
    the controller's state - the order the node and the twin run it in (under sim time). A
    sample the sensor dropped is not in the rows: its tick, if one was due there, is missed."""
    stream = task.stream()
    chain = Chain(urdf, task.base_frame, task.tool_frame)
    for stamp, state, q in zip(stamps_ns.tolist(), states, joints_rad, strict=True):
        if stream.due(stamp):
            stream.tick(stamp, chain, q)
            stream.notices.clear()
        stream.controller_row(stamp, state)
    return stream


def arm_series(twin: ArmRun, dt_ns: int, interface: str) -> dict[str, Any]:
    """An arm run as ``force_bag export`` writes a bag of it: the samples the controller
    answered, stamped as sim_arm stamps them (n dt_ns), with the wrench, every joint's state and
    the arm's ground truth at each."""
    controlled = np.isfinite(twin.states[:, FIELD['stamp_s']])
    stamps = (np.arange(twin.t_s.size, dtype=np.int64) * dt_ns)[controlled]
    wrench = {f'{kind}_{a}': twin.wrench[controlled, 3 * k + i] for k, kind in enumerate(('force', 'torque'))
              for i, a in enumerate('xyz')}  # fmt: skip
    joints = {
        'position': twin.joints_rad[controlled],
        'velocity': twin.joint_velocities_rad_per_s[controlled],
        'effort': twin.joint_efforts_n_m[controlled],
    }
    truth = {'spring_force_n': twin.spring_force_n[controlled]}
    for i, a in enumerate('xyz'):
        truth[f'contact_force_{a}'] = twin.true_force_n[controlled, i]
        truth[f'contact_torque_{a}'] = twin.true_torque_n_m[controlled, i]
        truth[f'tip_{a}'] = twin.tip_m[controlled, i]
        truth[f'surface_normal_{a}'] = twin.contact[controlled, i]
        truth[f'friction_force_{a}'] = twin.contact[controlled, 4 + i]
        truth[f'surface_point_{a}'] = twin.contact[controlled, 7 + i]
    truth['normal_force_n'] = twin.contact[controlled, 3]
    return series_columns(stamps, twin.states[controlled], interface, wrench, joints, arm_truth=truth)


def offline_metrics(experiment: Experiment) -> list[dict[str, Any]]:
    """The metrics of every case, offline (what the report compares the bags with)."""
    return [run_metrics(run) for run in run_offline(experiment)[1]]

"""The offline backend of the experiments: every case through the vectorised simulator at once.

Each case's stage and controller configuration is built exactly as the nodes build it
(``Experiment.configs``), the cases run in one batch of sim_stage.offline, and each run is laid
out as the controller's state topic would carry it, so that ``run_metrics`` gives the same
numbers from it as from a bag of the node graph. This is the one offline path: ``force_experiment
run --backend offline``, ``force_experiment sweep``, the report's comparison column and the
paper tests all go through :func:`run_offline`. No ROS imports.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from force_control.bags.analysis import FIELD, RunData, run_metrics
from force_control.core.laws import CONTROLLERS
from force_control.protocol import STATE_FIELDS
from sim_stage.experiments.spec import Case, Experiment
from sim_stage.graph.spec import CONTROLLER
from sim_stage.offline import simulate
from sim_stage.scenario import Trajectories


def offline_run(tr: Trajectories, i: int, controller: Mapping[str, Any], reference: Any) -> RunData:
    """Scenario ``i`` of ``tr`` laid out as the controller's state topic would carry it."""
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
    return RunData(state, reference, {CONTROLLER: dict(controller)})


def run_offline(
    experiment: Experiment, progress: Callable[[int, int, float], None] | None = None
) -> tuple[list[Case], list[RunData]]:
    """Every case through the vectorised simulator, in one batch.

    ``progress(done_steps, total_steps, elapsed_s)`` is called as the batch advances.
    """
    cases = experiment.cases()
    scenarios, values = [], []
    for case in cases:
        stage, controller = experiment.configs(case)
        scenarios.append(stage.scenario(controller, experiment.duration_s, case.name))
        recorded = {
            'controller': controller.law.controller,
            'k_f': controller.law.k_f,
            'command_interface': controller.command.interface,
        }
        values.append((recorded, controller.reference))
    tr = simulate(scenarios, progress=progress)
    return cases, [offline_run(tr, i, v, ref) for i, (v, ref) in enumerate(values)]


def offline_metrics(experiment: Experiment) -> list[dict[str, Any]]:
    """The metrics of every case, offline (what the report compares the bags with)."""
    return [run_metrics(run) for run in run_offline(experiment)[1]]

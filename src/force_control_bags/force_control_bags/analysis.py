"""Metrics of a recorded run, from its bag alone (no ROS): what ``force_bag analyse`` prints.

The run's data is force_control_bags.run's: the controller's state rows, the reference its
recorded parameters describe, the axis velocity and the ground truth on the same stamps. The
stage's and the controller's /diagnostics carry the loop figures. The metrics themselves are
force_control.core.metrics's. A bag that holds several runs (the controller started again
under the same name while recording) is analysed run by run (:func:`analyse_runs`), each on
its own parameters and its own share of /diagnostics.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from force_control.core.laws import CONTROLLERS, FLAG_CONTACT
from force_control.core.metrics import (
    SETTLE_BAND,
    AnalysisError,
    estimate_metrics,
    inner_loop_metrics,
    seen_compliance,
    steady_window,
    step_metrics,
    tracking_errors,
)
from force_control.core.safety import stop_description
from force_control.params import NODE_NAME
from force_control_bags.format import BagError
from force_control_bags.reader import Bag, read_topics
from force_control_bags.run import FloatArray, RunData, load_runs


def _contact_events(flags: FloatArray) -> int:
    contact = (flags.astype(np.int64) & FLAG_CONTACT) > 0
    return int(np.count_nonzero(contact[1:] != contact[:-1]))


def _safety_stops(stop: FloatArray) -> list[str]:
    starts = np.nonzero((stop[1:] != 0) & (stop[:-1] == 0))[0] + 1
    if stop.size and stop[0] != 0:
        starts = np.concatenate(([0], starts))
    return [stop_description(int(stop[i])) for i in starts]


def diagnostic_statuses(bag: Bag) -> Iterator[tuple[float, Any]]:
    """Every status on the bag's ``/diagnostics``, in order, with its report's stamp (s)."""
    for _, reported_s, status in _diagnostics(bag):
        yield reported_s, status


def _diagnostics(bag: Bag) -> list[tuple[int, float, Any]]:
    """Every status on the bag's ``/diagnostics``, in order: its log time (ns), its report's stamp (s)."""
    if '/diagnostics' not in bag.topics:
        return []
    from rosbags.typesys import Stores, get_typestore  # only the ~1 Hz diagnostics need it

    store = get_typestore(Stores.ROS2_JAZZY)
    data = read_topics(bag, ['/diagnostics'])['/diagnostics']
    statuses: list[tuple[int, float, Any]] = []
    for log_ns, payload in zip(data.log_time_ns, data.payloads, strict=True):
        array: Any = store.deserialize_cdr(payload, 'diagnostic_msgs/msg/DiagnosticArray')
        reported_s = array.header.stamp.sec + array.header.stamp.nanosec * 1e-9
        statuses.extend((log_ns, reported_s, status) for status in array.status)
    return statuses


# The simulators' per-second loop reports on /diagnostics: the 1-D stage's and the arm's.
SIMULATOR_LOOPS = ('sim_stage: loop', 'sim_arm: loop')


# A span of log times (ns): a run's share of the bag.
Span = tuple[float, float]
WHOLE: Span = (-math.inf, math.inf)


def loop_statistics(
    bag: Bag,
    until_s: float = math.inf,
    simulator_span: Span = WHOLE,
    controller_span: Span = WHOLE,
    statuses: list[tuple[int, float, Any]] | None = None,
) -> dict[str, float]:
    """The simulator's per-second loop reports summed (counts) or worst-cased (latencies), and the
    controller's own: samples it skipped behind newer ones, and the worst safe-stop code.

    The controller's reports count up to ``until_s`` (its last state's stamp, s): after it the
    stage has gone (stopped first at the end of a run) and the stale stop that follows is the
    teardown's, not the run's. A stop during the run is in the states anyway. Of a bag of
    several runs, a run counts the simulator's reports logged in ``simulator_span`` and the
    controller's in ``controller_span`` (log times, ns; the bounds included)."""
    totals: dict[str, float] = {}
    for log_ns, reported_s, status in _diagnostics(bag) if statuses is None else statuses:
        if status.name == 'outer_force_controller':
            if reported_s > until_s or not controller_span[0] <= log_ns <= controller_span[1]:
                continue
            for kv in status.values:
                if kv.key in ('skipped_samples', 'safe_stop'):  # a running count, a code
                    key = f'controller_{kv.key}'
                    totals[key] = max(totals.get(key, 0.0), float(kv.value))
        if status.name not in SIMULATOR_LOOPS or not simulator_span[0] < log_ns <= simulator_span[1]:
            continue
        for kv in status.values:
            try:
                value = float(kv.value)
            except ValueError:
                continue
            if kv.key in ('ticks', 'late_commands', 'missing_commands', 'stale_commands'):
                totals[kv.key] = totals.get(kv.key, 0.0) + value
            elif kv.key in ('coasted_ticks', 'limited_commands'):  # the arm's running counts
                totals[kv.key] = max(totals.get(kv.key, 0.0), value)
            elif kv.key.endswith('_ms') and math.isfinite(value):
                totals[f'worst_{kv.key}'] = max(totals.get(f'worst_{kv.key}', 0.0), value)
    return totals


def single_run(bag: Bag) -> RunData:
    """The run of a bag of one; BagError for a bag of several, which :func:`analyse_runs` analyses."""
    runs = load_runs(bag)
    if len(runs) > 1:
        msg = f'{bag.directory}: it holds {len(runs)} runs (the controller started again while recording)'
        raise BagError(msg)
    return runs[0]


def analyse(bag: Bag, run: RunData | None = None) -> dict[str, Any]:
    """Every metric of a bag of one run as a JSON-ready dict (``run``: its state, if loaded
    already); BagError for a bag of several runs, which :func:`analyse_runs` analyses."""
    run = run or single_run(bag)
    until_s = float(run.column('stamp_s')[-1])
    return {'bag': str(bag.directory), **run_metrics(run), 'loop': loop_statistics(bag, until_s)}


def analyse_runs(bag: Bag, runs: list[RunData] | None = None) -> list[dict[str, Any]]:
    """Every metric of each run of a bag, in order (``runs``: its runs, if loaded already).

    A bag of one run gives what :func:`analyse` gives. Of several, each result says which run
    it is (``run``, from 1, of ``runs``) and when its first and last rows were logged
    (``logged_from_ns``, ``logged_to_ns``); the simulator's loop reports count in the run they
    were logged in (from just after the previous run's last row to its own last, the last run
    to the bag's end), the controller's between its first and last rows."""
    runs = runs or load_runs(bag)
    if len(runs) == 1:
        return [analyse(bag, runs[0])]
    statuses = _diagnostics(bag)
    results = []
    for i, run in enumerate(runs):
        assert run.log_time_ns is not None  # runs read from a bag have their log times
        first, last = int(run.log_time_ns[0]), int(run.log_time_ns[-1])
        previous = -math.inf if i == 0 else float(runs[i - 1].log_time_ns[-1])  # type: ignore[index]
        loop = loop_statistics(
            bag,
            float(run.column('stamp_s')[-1]),
            (previous, math.inf if i == len(runs) - 1 else last),
            (first, last),
            statuses,
        )
        results.append(
            {
                'bag': str(bag.directory),
                'run': run.run,
                'runs': run.runs,
                'logged_from_ns': first,
                'logged_to_ns': last,
                **run_metrics(run),
                'loop': loop,
            }
        )
    return results


def controller_of(run: RunData) -> str:
    """The law running at the end of the run (the state's ``mode``), or 'unknown'."""
    mode = int(run.column('mode')[-1])
    return CONTROLLERS[mode] if 0 <= mode < len(CONTROLLERS) else 'unknown'


def run_metrics(run: RunData) -> dict[str, Any]:
    """The metrics of one run (from a bag, or laid out the same way by the offline backend)."""
    t = run.column('t_s')
    force, desired = run.column('f_n'), run.column('f_d_n')
    controller = controller_of(run)
    ref = run.reference
    recorded = run.parameters.get(NODE_NAME, {})
    result: dict[str, Any] = {
        'controller': controller,
        'command_interface': recorded.get('command_interface', 'velocity'),
        'reference': 'topic' if recorded.get('reference.type') == 'topic' else ref.type,
        'frequency_hz': ref.frequency_hz if ref.type in ('sine', 'chirp') else None,
        'k_f': recorded.get('k_f'),
        'duration_s': float(run.column('stamp_s')[-1] - run.column('stamp_s')[0]),
        'samples': int(t.size),
        'contact_events': _contact_events(run.column('flags')),
        'safety_stops': _safety_stops(run.column('stop')),
    }
    try:
        errors = tracking_errors(t, force, desired, ref)
        result.update(
            peak_error_pct=errors.peak_error_pct,
            rms_error_pct=errors.rms_error_pct,
            window_start_s=errors.window_start_s,
        )
    except AnalysisError as exc:
        result.update(peak_error_pct=None, rms_error_pct=None, error_metric_note=str(exc))
    if ref.type == 'step':
        try:
            step = step_metrics(t, force, ref)
            result.update(
                time_constant_s=step.time_constant_s,
                settling_time_s=step.settling_time_s,
                overshoot_pct=step.overshoot_pct,
                steady_error_pct=step.steady_error_pct,
            )
        except AnalysisError as exc:
            result.update(
                time_constant_s=None,
                settling_time_s=None,
                overshoot_pct=None,
                steady_error_pct=None,
                step_metric_note=str(exc),
            )
    result.update(_estimate(run, controller))
    result.update(_seen_compliance(run, result['gamma_hat_steady_mean'], controller))
    result.update(_inner_loop(run, result['k_f']))
    result.update(_true_force(run, result['gamma_hat_steady_mean']))
    result.update(run.measured or {})
    return result


def _true_force(run: RunData, gamma_hat_steady_mean: float | None) -> dict[str, Any]:
    """With a simulated stage's ground truth: the errors of the true contact force (the
    sensed one's are peak_error_pct and rms_error_pct), and gamma_hat's steady mean against
    the true compliance 1/k over the same window."""
    if run.truth is None:
        return {}
    t, desired = run.column('t_s'), run.column('f_d_n')
    try:
        errors = tracking_errors(t, run.truth['contact_force_n'], desired, run.reference)
    except AnalysisError as exc:
        return {'true_peak_error_pct': None, 'true_rms_error_pct': None, 'true_metric_note': str(exc)}
    compliance = float(np.nanmean(1.0 / run.truth['stiffness_n_per_m'][steady_window(t, run.reference)]))
    error = None if gamma_hat_steady_mean is None else (gamma_hat_steady_mean - compliance) / compliance * 100.0
    return {
        'true_peak_error_pct': errors.peak_error_pct,
        'true_rms_error_pct': errors.rms_error_pct,
        'true_compliance_m_per_n': compliance,
        'gamma_hat_error_pct': error,
    }


def _estimate(run: RunData, controller: str) -> dict[str, Any]:
    """gamma_hat over the steady window: the constant gamma of SPR and TTC, TTCA's estimate."""
    t, gamma_hat = run.column('t_s'), run.column('gamma_hat_m_per_n')
    band = f'gamma_hat_settle_{round(SETTLE_BAND * 100)}pct_s'
    try:
        estimate = estimate_metrics(t, gamma_hat, run.reference)
    except AnalysisError as exc:
        return {'gamma_hat_steady_mean': None, 'gamma_hat_metric_note': str(exc)}
    if controller != 'ttca':
        return {'gamma_hat_steady_mean': estimate.steady_mean_m_per_n}
    return {
        'gamma_hat_steady_mean': estimate.steady_mean_m_per_n,
        'gamma_hat_ripple_pct': estimate.ripple_pct,
        band: estimate.settle_s,
    }


def _seen_compliance(run: RunData, gamma_hat_steady_mean: float | None, controller: str) -> dict[str, Any]:
    """The compliance the law's motion met (from the run's own rows, so on any hardware), and
    TTCA's estimate against it."""
    try:
        seen = seen_compliance(run.column('t_s'), run.column('xd_dot_m_per_s'), run.column('f_n'), run.reference)
    except AnalysisError as exc:
        return {'seen_compliance_m_per_n': None, 'seen_compliance_note': str(exc)}
    result: dict[str, Any] = {'seen_compliance_m_per_n': seen}
    if controller == 'ttca' and gamma_hat_steady_mean is not None:
        result['gamma_hat_seen_error_pct'] = (gamma_hat_steady_mean - seen) / seen * 100.0
    return result


INNER_LOOP_KEYS = (
    'velocity_reference_peak_m_per_s',
    'velocity_error_peak_pct',
    'velocity_error_rms_pct',
    'force_error_bound_ratio',
)


def _inner_loop(run: RunData, k_f: Any) -> dict[str, Any]:
    """The inner loop's figures, where the run has the axis velocity and a force gain."""
    if run.velocity_m_per_s is None or not isinstance(k_f, int | float) or not k_f > 0:
        return {}
    try:
        loop = inner_loop_metrics(
            run.column('t_s'),
            run.column('xd_dot_m_per_s'),
            run.velocity_m_per_s,
            run.column('df_n'),
            k_f,
            run.reference,
        )
    except AnalysisError as exc:
        return {**dict.fromkeys(INNER_LOOP_KEYS), 'inner_loop_metric_note': str(exc)}
    return {key: getattr(loop, key) for key in INNER_LOOP_KEYS}

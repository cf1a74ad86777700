"""Metrics of a recorded run, from its bag alone (no ROS): what ``force_bag analyse`` prints.

The controller's state topic says what the controller saw each cycle (stamp, reference
time, f_d, f, df, xd_dot, the arm's command, gamma_hat, mode, flags, stop: a ControllerState,
or the Float64MultiArray of older bags); the bag's recorded parameters say
which law, gains and reference produced it; the stage's /diagnostics carry the loop figures.
Decoding is vectorised (force_control.bags.decode); the metrics are force_control.core.metrics's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from force_control.bags import decode as cdr
from force_control.bags.chunks import read_topic_buffers
from force_control.bags.format import BagError
from force_control.bags.reader import Bag, read_topics
from force_control.config import controller_config
from force_control.core.laws import CONTROLLERS, FLAG_CONTACT
from force_control.core.metrics import AnalysisError, step_metrics, tracking_errors
from force_control.core.reference import ReferenceParams
from force_control.core.safety import stop_description
from force_control.params import CONTROLLER_PARAMS, NODE_NAME
from force_control.protocol import LEGACY_STATE_FIELDS, LEGACY_STATE_TYPE, STATE_FIELDS, STATE_TYPE

STATE_TOPIC = '/outer_force_controller/state'
FIELD = {name: i for i, name in enumerate(STATE_FIELDS)}
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RunData:
    """The controller's state, one row per cycle, with the run's reference."""

    state: FloatArray  # (cycles, fields), columns named by STATE_FIELDS
    reference: ReferenceParams
    parameters: dict[str, dict[str, Any]]

    def column(self, name: str) -> FloatArray:
        values: FloatArray = self.state[:, FIELD[name]]
        return values


def _state_rows(bag: Bag, messages: cdr.Messages) -> FloatArray:
    """The state topic's messages as rows of STATE_FIELDS: a ControllerState, or the
    Float64MultiArray of bags recorded before it (their missing 'command' column is NaN)."""
    type_name = bag.topics[STATE_TOPIC].type_name
    if type_name == STATE_TYPE:
        return cdr.controller_state(messages)
    if type_name != LEGACY_STATE_TYPE:
        msg = f'{bag.directory}: {STATE_TOPIC} is a {type_name}, expected {STATE_TYPE}'
        raise BagError(msg)
    legacy = cdr.float64_multi_array(messages)
    if legacy.shape[1] != len(LEGACY_STATE_FIELDS):
        msg = f'{bag.directory}: {STATE_TOPIC} rows have {legacy.shape[1]} fields, expected {len(LEGACY_STATE_FIELDS)}'
        raise BagError(msg)
    state = np.full((legacy.shape[0], len(STATE_FIELDS)), np.nan)
    for i, name in enumerate(LEGACY_STATE_FIELDS):
        state[:, FIELD[name]] = legacy[:, i]
    return state


def load_run(bag: Bag) -> RunData:
    """Decode the controller state of a bag and rebuild its reference from the parameters."""
    if STATE_TOPIC not in bag.topics:
        msg = f'{bag.directory}: no {STATE_TOPIC} in the bag, so nothing says what the controller saw'
        raise BagError(msg)
    messages = read_topic_buffers(bag, [STATE_TOPIC])[STATE_TOPIC]
    if not len(messages):
        msg = f'{bag.directory}: {STATE_TOPIC} has no messages'
        raise BagError(msg)
    state = _state_rows(bag, messages)
    parameters = bag.run_parameters()
    if NODE_NAME not in parameters:
        msg = (
            f'{bag.directory}: the bag holds no parameters of {NODE_NAME}, so its reference is '
            'unknown (record with bag_recorder, or reindex a killed recording to recover them)'
        )
        raise BagError(msg)
    recorded = parameters[NODE_NAME]
    names = {spec.name for spec in CONTROLLER_PARAMS}
    known = {k: v for k, v in recorded.items() if k in names}  # rclpy adds use_sim_time etc.
    try:
        reference = controller_config(known).reference
    except Exception as exc:  # a bag from another version or a hand-made one: say which
        msg = f'{bag.directory}: its recorded controller parameters do not describe a reference ({exc})'
        raise BagError(msg) from None
    return RunData(state, reference, parameters)


def _contact_events(flags: FloatArray) -> int:
    contact = (flags.astype(np.int64) & FLAG_CONTACT) > 0
    return int(np.count_nonzero(contact[1:] != contact[:-1]))


def _safety_stops(stop: FloatArray) -> list[str]:
    starts = np.nonzero((stop[1:] != 0) & (stop[:-1] == 0))[0] + 1
    if stop.size and stop[0] != 0:
        starts = np.concatenate(([0], starts))
    return [stop_description(int(stop[i])) for i in starts]


def _convergence_time(t: FloatArray, gamma_hat: FloatArray, tolerance: float = 0.02) -> float:
    """First time after which gamma_hat stays within ``tolerance`` of its final value."""
    final = gamma_hat[-1]
    outside = np.nonzero(np.abs(gamma_hat - final) > tolerance * abs(final))[0]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] + 1 >= t.size:
        return math.inf
    return float(t[outside[-1] + 1])


def loop_statistics(bag: Bag) -> dict[str, float]:
    """The stage's per-second loop reports summed (counts) or worst-cased (latencies), and the
    controller's own: samples it skipped behind newer ones, and the worst safe-stop code."""
    if '/diagnostics' not in bag.topics:
        return {}
    from rosbags.typesys import Stores, get_typestore  # only the ~1 Hz diagnostics need it

    store = get_typestore(Stores.ROS2_JAZZY)
    totals: dict[str, float] = {}
    for payload in read_topics(bag, ['/diagnostics'])['/diagnostics'].payloads:
        array: Any = store.deserialize_cdr(payload, 'diagnostic_msgs/msg/DiagnosticArray')
        for status in array.status:
            if status.name == 'outer_force_controller':
                for kv in status.values:
                    if kv.key in ('skipped_samples', 'safe_stop'):  # a running count, a code
                        key = f'controller_{kv.key}'
                        totals[key] = max(totals.get(key, 0.0), float(kv.value))
            if status.name != 'sim_stage: loop':
                continue
            for kv in status.values:
                try:
                    value = float(kv.value)
                except ValueError:
                    continue
                if kv.key in ('ticks', 'late_commands', 'missing_commands', 'stale_commands'):
                    totals[kv.key] = totals.get(kv.key, 0.0) + value
                elif kv.key.endswith('_ms') and math.isfinite(value):
                    totals[f'worst_{kv.key}'] = max(totals.get(f'worst_{kv.key}', 0.0), value)
    return totals


def analyse(bag: Bag, run: RunData | None = None) -> dict[str, Any]:
    """Every metric of one bag as a JSON-ready dict (``run``: its state, if loaded already)."""
    return {'bag': str(bag.directory), **run_metrics(run or load_run(bag)), 'loop': loop_statistics(bag)}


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
        'gamma_hat_final': float(run.column('gamma_hat_m_per_n')[-1]),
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
    if controller == 'ttca':
        result['gamma_hat_convergence_s'] = _convergence_time(t, run.column('gamma_hat_m_per_n'))
    return result

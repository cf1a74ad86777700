"""A recorded run's data, from its bag alone (no ROS): what the metrics and the exports read.

The controller's state topic says what the controller saw each cycle (stamp, reference
time, f_d, f, df, xd_dot, the arm's command, gamma_hat, mode, flags, stop: a ControllerState,
or the Float64MultiArray of older bags); the bag's recorded parameters say which law, gains
and reference produced it. The axis velocity (/joint_states) and a simulated stage's ground
truth are joined onto the state's rows by the sample stamp. Decoding is vectorised
(force_control_bags.decode).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from force_control.config import controller_config
from force_control.core.reference import ReferenceParams
from force_control.params import CONTROLLER_PARAMS, NODE_NAME
from force_control.protocol import (
    JOINT_STATES_TOPIC,
    LEGACY_STATE_FIELDS,
    LEGACY_STATE_TYPE,
    STATE_FIELDS,
    STATE_TYPE,
)
from force_control_bags import decode as cdr
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.format import BagError
from force_control_bags.reader import Bag

STATE_TOPIC = f'/{NODE_NAME}/state'
JOINT_TOPIC = '/' + JOINT_STATES_TOPIC
TRUTH_TOPIC = '/sim_stage/ground_truth'
TRUTH_FIELDS = ('contact_force_n', 'position_m', 'velocity_m_per_s', 'velocity_reference_m_per_s', 'stiffness_n_per_m')
FIELD = {name: i for i, name in enumerate(STATE_FIELDS)}
FloatArray = npt.NDArray[np.float64]
IntArray = cdr.IntArray


@dataclass(frozen=True)
class RunData:
    """The controller's state, one row per cycle, with the run's reference."""

    state: FloatArray  # (cycles, fields), columns named by STATE_FIELDS
    reference: ReferenceParams
    parameters: dict[str, dict[str, Any]]
    # The axis velocity at each row's sample (m/s, + pressing: press_direction times the one
    # joint's velocity of /joint_states at the row's stamp; NaN where none), None if unknown.
    velocity_m_per_s: FloatArray | None = None
    # A simulated stage's ground truth at each row's sample (TRUTH_FIELDS), None if not recorded.
    truth: dict[str, FloatArray] | None = None
    # Each row's sample stamp in ns, exact where the bag has it (None for a run not from a bag).
    stamp_ns: IntArray | None = None

    def column(self, name: str) -> FloatArray:
        values: FloatArray = self.state[:, FIELD[name]]
        return values


def _state_rows(bag: Bag, messages: cdr.Messages) -> tuple[FloatArray, IntArray]:
    """The state topic's messages as rows of STATE_FIELDS, and their stamps in ns: a
    ControllerState, or the Float64MultiArray of bags recorded before it (their missing
    'command' column is NaN, their stamp the row's, rounded to ns)."""
    type_name = bag.topics[STATE_TOPIC].type_name
    if type_name == STATE_TYPE:
        fields = cdr.decode(STATE_TYPE, messages)
        return cdr.controller_state_rows(fields), fields['stamp_ns'].astype(np.int64)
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
    return state, np.round(state[:, FIELD['stamp_s']] * 1e9).astype(np.int64)


def load_run(bag: Bag) -> RunData:
    """Decode the controller state of a bag and rebuild its reference from the parameters."""
    if STATE_TOPIC not in bag.topics:
        msg = f'{bag.directory}: no {STATE_TOPIC} in the bag, so nothing says what the controller saw'
        raise BagError(msg)
    messages = read_topic_buffers(bag, [STATE_TOPIC])[STATE_TOPIC]
    if not len(messages):
        msg = f'{bag.directory}: {STATE_TOPIC} has no messages'
        raise BagError(msg)
    state, stamps_ns = _state_rows(bag, messages)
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
    stamps_s = state[:, FIELD['stamp_s']]
    velocity = _axis_velocity(bag, stamps_s, recorded)
    return RunData(state, reference, parameters, velocity, _truth(bag, stamps_s), stamps_ns)


def _truth(bag: Bag, stamps_s: FloatArray) -> dict[str, FloatArray] | None:
    """The stage's ground truth at each state row's sample, if the bag has it."""
    if TRUTH_TOPIC not in bag.topics or not bag.topics[TRUTH_TOPIC].count:
        return None
    fields = cdr.stage_truth(read_topic_buffers(bag, [TRUTH_TOPIC])[TRUTH_TOPIC])
    stamps = fields['stamp_ns'].astype(np.int64) / 1e9
    return {name: at_stamps(stamps_s, stamps, fields[name].astype(np.float64)) for name in TRUTH_FIELDS}


def at_stamps(stamps_s: FloatArray, other_s: FloatArray, values: FloatArray) -> FloatArray:
    """``values`` (one per ``other_s`` stamp) at each of ``stamps_s`` that also stamps one of
    them, NaN elsewhere: topics joined on the sample stamp (both in s from the same ns)."""
    result = np.full(stamps_s.shape, np.nan)
    if not other_s.size:
        return result
    order = np.argsort(other_s, kind='stable')
    other, ordered = other_s[order], values[order]
    index = np.minimum(np.searchsorted(other, stamps_s), other.size - 1)
    found = other[index] == stamps_s
    result[found] = ordered[index[found]]
    return result


def _axis_velocity(bag: Bag, stamps_s: FloatArray, recorded: dict[str, Any]) -> FloatArray | None:
    """The one joint's velocity at each state row's sample, along the law's axis."""
    if JOINT_TOPIC not in bag.topics or not bag.topics[JOINT_TOPIC].count:
        return None
    joints = cdr.joint_state(read_topic_buffers(bag, [JOINT_TOPIC])[JOINT_TOPIC])
    velocity = joints['velocity']
    if velocity.ndim != 2 or velocity.shape[1] != 1:
        return None  # an arm of several joints: no one joint is the force axis
    direction = float(recorded.get('press_direction', 1))
    stamps = joints['stamp_ns'].astype(np.int64) / 1e9
    return direction * at_stamps(stamps_s, stamps, velocity[:, 0].astype(np.float64))

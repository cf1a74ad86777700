"""Every recorded signal of a run on one time base: what ``force_bag export`` writes (no ROS).

The time base is the controller's state topic, one row per control cycle, stamped with the
wrench sample the cycle answered (``stamp_ns``). The other per-sample topics are joined on
their header stamps, so a row holds sample n of every topic; a topic without a message for a
row's stamp (a dropped sample, a topic not recorded) is NaN there. Every column name ends with
its unit:

* the controller's state: ``stamp_ns``, ``t_s``, ``f_d_n``, ``fd_dot_n_per_s``, ``f_n``,
  ``df_n``, ``xd_dot_m_per_s``, the arm's command (``command_m_per_s`` for a velocity or twist
  interface, ``command_m`` for a position one), ``gamma_hat_m_per_n``, ``mode``, ``flags``,
  ``stop`` (codes, no unit);
* the wrench: ``wrench_force_{x,y,z}_n``, ``wrench_torque_{x,y,z}_n_m``;
* the joint state: ``joint_position_m``, ``joint_velocity_m_per_s``, ``joint_effort_n`` for a
  one-joint (prismatic) axis such as the simulated stage; ``joint<i>_position`` etc. without a
  unit for an arm of several joints (rad, rad/s, N m for revolute joints);
* a simulated stage's ground truth: ``truth_contact_force_n``, ``truth_position_m``,
  ``truth_velocity_m_per_s``, ``truth_velocity_reference_m_per_s``, ``truth_stiffness_n_per_m``;
* the simulated arm's ground truth (/sim_arm/ground_truth): the plate's spring
  ``truth_spring_force_n``, the true contact wrench on the tool in tool0 (before the sensor)
  ``truth_contact_force_{x,y,z}_n``, ``truth_contact_torque_{x,y,z}_n_m``, and the tool tip in
  the base frame ``truth_tip_{x,y,z}_m``.

Formats: CSV (a header of the column names, numbers with 17 significant digits, so that they
read back exactly), NumPy ``.npz`` (one array per column) and Parquet where pyarrow is
installed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from force_control import protocol
from force_control.protocol import STATE_FIELDS
from force_control_bags import decode as cdr
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.format import BagError
from force_control_bags.reader import Bag
from force_control_bags.run import FIELD, JOINT_TOPIC, TRUTH_FIELDS, TRUTH_TOPIC, at_stamps, load_run

WRENCH_TOPIC = '/' + protocol.WRENCH_TOPIC
ARM_TRUTH_TOPIC = '/sim_arm/ground_truth'
FORMATS = ('csv', 'npz', 'parquet')
# The topics an export joins by default, beside the state (the time base).
SERIES_TOPICS = (WRENCH_TOPIC, JOINT_TOPIC, TRUTH_TOPIC, ARM_TRUTH_TOPIC)
# The arm's ground truth in an export: (ArmTruth's field as force_control_bags.decode names it, column).
ARM_TRUTH_COLUMNS = (
    ('spring_force_n', 'truth_spring_force_n'),
    *((f'contact_force_{a}', f'truth_contact_force_{a}_n') for a in 'xyz'),
    *((f'contact_torque_{a}', f'truth_contact_torque_{a}_n_m') for a in 'xyz'),
    *((f'tip_{a}', f'truth_tip_{a}_m') for a in 'xyz'),
    *((f'surface_normal_{a}', f'truth_surface_normal_{a}') for a in 'xyz'),
    ('normal_force_n', 'truth_normal_force_n'),
    *((f'friction_force_{a}', f'truth_friction_force_{a}_n') for a in 'xyz'),
    *((f'surface_point_{a}', f'truth_surface_point_{a}_m') for a in 'xyz'),
)

Column = npt.NDArray[np.generic]


def series_columns(
    stamps_ns: Column,
    state: npt.NDArray[np.float64],
    command_interface: str,
    wrench: Mapping[str, Column] | None = None,
    joints: Mapping[str, Column] | None = None,
    truth: Mapping[str, Column] | None = None,
    arm_truth: Mapping[str, Column] | None = None,
) -> dict[str, Column]:
    """The columns, named as the module says, from the state rows (``STATE_FIELDS``) stamped
    ``stamps_ns``, and the wrench's ``force_x`` ... ``torque_z`` and the joint state's
    ``position``, ``velocity``, ``effort`` (messages, joints) and the stage's ground truth's
    TRUTH_FIELDS, or the arm's (the fields of ARM_TRUTH_COLUMNS), already at those stamps."""
    command = 'command_m' if command_interface == 'position' else 'command_m_per_s'
    columns: dict[str, Column] = {'stamp_ns': stamps_ns.astype(np.int64)}
    for name in STATE_FIELDS:
        if name != 'stamp_s':
            columns[command if name == 'command' else name] = state[:, FIELD[name]]
    if wrench is not None:
        for kind, unit in (('force', 'n'), ('torque', 'n_m')):
            for axis in 'xyz':
                columns[f'wrench_{kind}_{axis}_{unit}'] = wrench[f'{kind}_{axis}']
    if joints is not None:  # a field a joint state leaves empty (effort, often) has no column
        one = joints['position'].shape[1] == 1
        units = {'position': 'm', 'velocity': 'm_per_s', 'effort': 'n'}
        for field in ('position', 'velocity', 'effort'):
            for i in range(joints[field].shape[1]):
                columns[f'joint_{field}_{units[field]}' if one else f'joint{i}_{field}'] = joints[field][:, i]
    if truth is not None:
        for name in TRUTH_FIELDS:
            columns[f'truth_{name}'] = truth[name]
    if arm_truth is not None:
        for field, column in ARM_TRUTH_COLUMNS:
            columns[column] = arm_truth[field]
    return columns


def joined_at(
    stamps_s: npt.NDArray[np.float64], fields: Mapping[str, Column], names: Iterable[str]
) -> dict[str, Column]:
    """The ``names`` of a decoded topic (``fields``, with its ``stamp_ns``) at each of
    ``stamps_s`` (the state's rows), NaN where it has no message stamped so."""
    other = fields['stamp_ns'].astype(np.int64) / 1e9
    result = {}
    for name in names:
        values = fields[name].astype(np.float64)
        flat = values.reshape(values.shape[0], -1)  # (messages, joints), or one column
        out = np.full((stamps_s.size, flat.shape[1]), np.nan)
        for j in range(flat.shape[1]):
            out[:, j] = at_stamps(stamps_s, other, flat[:, j])
        result[name] = out.reshape((stamps_s.size, *values.shape[1:]))
    return result


def bag_series(bag: Bag, topics: Iterable[str] = SERIES_TOPICS) -> dict[str, Column]:
    """The run's columns, in order (the state's, then each of ``topics`` that the bag has)."""
    topics = list(topics)
    unknown = sorted(set(topics) - set(SERIES_TOPICS))
    if unknown:
        msg = f'cannot export {", ".join(unknown)}: the per-sample topics are {", ".join(SERIES_TOPICS)}'
        raise BagError(msg)
    run = load_run(bag)
    assert run.stamp_ns is not None  # a run from a bag has them
    stamps = run.stamp_ns
    stamps_s = stamps / 1e9
    wanted = [t for t in topics if t != TRUTH_TOPIC and t in bag.topics and bag.topics[t].count]
    buffers = read_topic_buffers(bag, wanted)

    wrench = None
    if WRENCH_TOPIC in buffers:
        names = [f'{k}_{a}' for k in ('force', 'torque') for a in 'xyz']
        wrench = joined_at(stamps_s, cdr.wrench_stamped(buffers[WRENCH_TOPIC]), names)
    joints = None
    if JOINT_TOPIC in buffers:
        joints = joined_at(stamps_s, cdr.joint_state(buffers[JOINT_TOPIC]), ('position', 'velocity', 'effort'))
    truth = run.truth if TRUTH_TOPIC in topics else None  # load_run joined it on the same stamps
    arm_truth = None
    if ARM_TRUTH_TOPIC in buffers:
        arm_truth = joined_at(
            stamps_s, cdr.arm_truth(buffers[ARM_TRUTH_TOPIC]), [field for field, _ in ARM_TRUTH_COLUMNS]
        )
    interface = str(bag.run_parameters().get('outer_force_controller', {}).get('command_interface', 'velocity'))
    return series_columns(stamps, run.state, interface, wrench, joints, truth, arm_truth)


def _text(values: Column) -> list[str]:
    if np.issubdtype(values.dtype, np.integer):
        return [str(int(v)) for v in values]
    return [f'{float(v):.17g}' for v in values]


def require_format(fmt: str) -> None:
    """BagError unless ``fmt`` can be written here (checked before long work, not after)."""
    if fmt not in FORMATS:
        msg = f'format {fmt!r}: expected one of {", ".join(FORMATS)}'
        raise BagError(msg)
    if fmt == 'parquet':
        try:
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            msg = 'parquet needs pyarrow (pip install pyarrow); csv and npz need nothing more'
            raise BagError(msg) from None


def write_series(columns: Mapping[str, Column], path: Path, fmt: str) -> None:
    """Write ``columns`` to ``path`` as CSV, .npz or Parquet."""
    require_format(fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == 'npz':
        with path.open('wb') as file:
            np.savez_compressed(file, **dict(columns))  # type: ignore[arg-type]
        return
    if fmt == 'parquet':
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({name: np.asarray(values) for name, values in columns.items()}), str(path))
        return
    texts = [_text(values) for values in columns.values()]
    with path.open('w', encoding='utf-8') as file:
        file.write(','.join(columns) + '\n')
        for row in zip(*texts, strict=True):
            file.write(','.join(row) + '\n')

"""A case's metrics from its bag: force_control_bags.analysis's, and for a case with a pose_path
task the figures along its path, as the offline backend gives them from the arm's twin
(offline_backend.path_figures). Used by the node-graph backend and the report, which analyse
every bag afresh. No ROS imports.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from force_control import layouts
from force_control_bags import decode
from force_control_bags.analysis import analyse, single_run
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.format import BagError
from force_control_bags.reader import Bag
from force_control_bags.run import JOINT_TOPIC, RunData, load_run
from force_control_bags.series import ARM_TRUTH_TOPIC, joined_at
from force_control_bags.topics import SURFACE_NORMAL_TOPIC, TARGET_TOPICS
from sim_stage.experiments.offline_backend import FloatArray, path_figures, replayed_stream
from sim_stage.experiments.spec import Case, Experiment


def analyse_case(bag: Bag, experiment: Experiment, case: Case, run: RunData | None = None) -> dict[str, Any]:
    """The bag's metrics (``run``: its state, if loaded already), with the figures along the
    path for a case with a task."""
    run = run or single_run(bag)
    result = analyse(bag, run)
    if experiment.task is not None:
        result.update(bag_moved(bag, experiment, case, run))
    return result


def bag_moved(bag: Bag, experiment: Experiment, case: Case, run: RunData | None = None) -> dict[str, Any]:
    """The moving figures of a bag of a case with a pose_path task, as the offline backend gives
    them from the twin (offline_backend.path_figures): the controller's states, the joint states
    and the arm's truth (contact) at each, and the normal estimate; the path's start, begin and
    end from the stream that pose_path ran, replayed on the bag's samples. The first target the
    bag holds must be that stream's first (else BagError, naming both)."""
    arm, controller = experiment.arm_configs(case)
    run = run or load_run(bag)
    assert run.stamp_ns is not None  # a run from a bag has them
    stamps = run.stamp_ns.astype(np.int64)
    stamps_s = stamps / 1e9
    topics = [t for t in (JOINT_TOPIC, ARM_TRUTH_TOPIC, SURFACE_NORMAL_TOPIC, TARGET_TOPICS[0]) if t in bag.topics]
    buffers = {t: b for t, b in read_topic_buffers(bag, topics).items() if len(b)}

    def joined(fields: dict[str, Any], names: list[str]) -> FloatArray:
        columns = joined_at(stamps_s, fields, names)
        return np.column_stack([columns[name] for name in names])

    missing = [t for t in (JOINT_TOPIC, ARM_TRUTH_TOPIC) if t not in buffers]
    if missing:
        msg = f'{bag.directory}: no {" or ".join(missing)}: the moving figures need the joints and the contact'
        raise BagError(msg)
    joints = joined(decode.joint_state(buffers[JOINT_TOPIC]), ['position'])
    truth = decode.arm_truth(buffers[ARM_TRUTH_TOPIC])
    contact_fields = [f'surface_normal_{a}' for a in 'xyz'] + ['normal_force_n']
    contact_fields += [f'friction_force_{a}' for a in 'xyz'] + [f'surface_point_{a}' for a in 'xyz']
    contact = joined(truth, contact_fields)
    estimate = np.full((stamps.size, 3), np.nan)
    if SURFACE_NORMAL_TOPIC in buffers:
        estimate = joined(decode.decode(layouts.VECTOR3_STAMPED, buffers[SURFACE_NORMAL_TOPIC]), ['x', 'y', 'z'])
    stream = replayed_stream(experiment.task_config(case), arm.urdf, stamps, run.state, joints)
    if TARGET_TOPICS[0] in buffers:
        first = int(decode.Cursor(buffers[TARGET_TOPICS[0]]).stamp_ns().min())
        if first != stream.began_ns:
            msg = (
                f'{bag.directory}: the first target pose is stamped {first} ns, but the path replayed on '
                f'the bag began at {stream.began_ns} ns: the bag is not of this case'
            )
            raise BagError(msg)
    return path_figures(stream, stamps, run.state, contact, joints, estimate, arm, controller)

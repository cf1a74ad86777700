"""Command-line changes to an experiment: ``-p node.param:=value``, ``--sweep`` and ``--zip``.

``-p sim_stage.k:=200.0`` sets a parameter for every case (ros2 run's ``-p name:=value``, with
the node in front); the value is read as YAML, exactly as a params file types it (``1`` is an
integer, and a double parameter refuses it: write ``1.0``). ``--sweep node.param=v1,v2,...``
adds an axis of the product, or replaces the values of the axis that already sets the
parameter; every ``--zip node.param=v1,v2,...`` of one command line makes up one axis whose
parameters take their i-th values together. A bad key or value is an ExperimentError naming it
and what is accepted, before anything runs. No ROS imports.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import yaml

from force_control.errors import ParamsError
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import ParamSpec, unknown_parameter
from force_control.pose_path_params import POSE_PATH_NODE, POSE_PATH_PARAMS
from sim_stage.arm.params import ARM_PARAMS
from sim_stage.arm.params import NODE_NAME as ARM
from sim_stage.experiments.spec import Axis, Experiment, ExperimentError, checked, parse_target, zipped_axes
from sim_stage.graph.spec import CONTROLLER, STAGE
from sim_stage.params import STAGE_PARAMS

TABLES: dict[str, tuple[ParamSpec, ...]] = {
    STAGE: STAGE_PARAMS,
    ARM: ARM_PARAMS,
    CONTROLLER: CONTROLLER_PARAMS,
    POSE_PATH_NODE: POSE_PATH_PARAMS,
}


def _value(text: str, spec: ParamSpec, flag: str) -> Any:
    """``text`` read as a params file reads a value, and checked against ``spec``."""
    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        value = text
    try:
        spec.check(value)
    except ParamsError as exc:
        msg = f'{flag}: {exc}'
        raise ExperimentError(msg) from None
    return value


def _spec(node: str, param: str, flag: str) -> ParamSpec:
    """The parameter's row. A read-only one is as good as any: every case starts its nodes
    (the graph's own parameters, such as ``mode``, are refused by :func:`checked`)."""
    specs = {spec.name: spec for spec in TABLES[node]}
    if param not in specs:
        raise ExperimentError(unknown_parameter(f'{flag}: {node}', param, specs))
    return specs[param]


def parse_assignment(text: str, flag: str = '-p') -> tuple[str, str, Any]:
    """``node.param:=value`` as (node, param, value), the value typed and checked."""
    name, sep, value = text.partition(':=')
    where = f'{flag} {text!r}'
    if not sep:
        msg = f'{where}: expected node.param:=value, e.g. outer_force_controller.k_f:=0.3'
        raise ExperimentError(msg)
    node, param = parse_target(name.strip(), where)
    return node, param, _value(value, _spec(node, param, where), where)


def parse_axis(text: str, flag: str = '--sweep') -> Axis:
    """``node.param=v1,v2,...`` as an axis, each value typed and checked."""
    name, sep, values = text.partition('=')
    where = f'{flag} {text!r}'
    name = name.removesuffix(':')  # node.param:=v1,v2 reads as well
    if not sep or not values.strip():
        msg = f'{where}: expected node.param=v1,v2,... e.g. outer_force_controller.k_f=0.1,0.2,0.5'
        raise ExperimentError(msg)
    node, param = parse_target(name.strip(), where)
    spec = _spec(node, param, where)
    parsed = tuple(_value(item, spec, where) for item in values.split(','))
    return Axis(node, param, param.split('.')[-1], parsed)


def with_overrides(
    experiment: Experiment, params: Sequence[str] = (), sweeps: Sequence[str] = (), zips: Sequence[str] = ()
) -> Experiment:
    """``experiment`` with the command line's ``-p``, ``--sweep`` and ``--zip`` applied, checked
    case by case like a file (so a value the cross-checks refuse names its case)."""
    if not (params or sweeps or zips):
        return experiment
    stage, controller = dict(experiment.stage), dict(experiment.controller)
    axes = list(experiment.axes)
    for text in sweeps:
        axis = parse_axis(text)
        index = next((i for i, d in enumerate(axes) if any((axis.node, axis.param) in a.targets for a in d)), None)
        if index is None:
            axes.append((axis,))
        elif len(axes[index]) > 1:
            msg = (
                f'--sweep {text!r}: {axis.node}.{axis.param} is zipped with other parameters in the '
                'experiment; give each of the zip as --zip'
            )
            raise ExperimentError(msg)
        else:  # the experiment's own axis: new values, same label and targets
            axes[index] = (replace(axes[index][0], values=axis.values),)
    if zips:
        members = [parse_axis(text, '--zip') for text in zips]
        zipped = {(a.node, a.param) for a in members}
        axes = [d for d in axes if not any(t in zipped for a in d for t in a.targets)]
        axes.append(zipped_axes(members, '--zip'))
    fixed = replace(experiment, axes=tuple(axes))
    simulator = experiment.simulator
    nodes = {simulator, CONTROLLER} | ({POSE_PATH_NODE} if experiment.task is not None else set())
    task = dict(experiment.task or {})

    def foreign(what: str, node: str) -> ExperimentError:
        """``what`` names ``node``, which the experiment does not run."""
        lacks = f'has no {node} task' if node == POSE_PATH_NODE else f'runs on {simulator}, not {node}'
        return ExperimentError(f'{what}: experiment {experiment.name!r} {lacks}')

    for node in {a.node for d in axes for a in d} - nodes:
        raise foreign(f'--sweep/--zip {node}.*', node)
    for text in params:
        node, param, value = parse_assignment(text)
        if node not in nodes:
            raise foreign(f'-p {text!r}', node)
        if (node, param) in fixed.swept():
            msg = f'-p {text!r}: {node}.{param} is swept by the experiment; give --sweep {node}.{param}=... instead'
            raise ExperimentError(msg)
        {simulator: stage, CONTROLLER: controller, POSE_PATH_NODE: task}[node][param] = value
    fixed = replace(fixed, stage=stage, controller=controller)
    return checked(replace(fixed, task=task) if experiment.task is not None else fixed)

"""Named experiments (config/experiments/*.yaml): the file format, its loader and the cases.

An experiment file says which params files to start from, what to override for every case,
how long each case runs and which parameters to sweep (the cases are the Cartesian product
of the ``sweep`` axes; a ``zip`` entry is one axis of several parameters whose values go
together, pairwise). A user adds an experiment by writing such a file::

    description: TTC at 2 Hz for several force gains
    notes: why the results look as they do (Markdown, printed in the report)
    duration_s: 20.0
    params_files: [jhu_stage.yaml, sine_test.yaml]   # in config/, later files win (none given:
                                                     # jhu_stage.yaml on the stage; [] for none)
    sim_stage: {}                                    # overrides for every case
    outer_force_controller: {controller: ttc, reference.frequency_hz: 2.0}
    sweep:
      - {param: outer_force_controller.k_f, label: kf, values: [0.1, 0.2, 0.5]}
      # An axis may set several parameters to each value (``param`` a list; ``label`` names it):
      # - {param: [sim_stage.servo_interface, outer_force_controller.command_interface],
      #    label: interface, values: [velocity, position]}
      # Values that vary together (TTC with one gamma, TTCA from another initial estimate):
      # - zip:
      #     - {param: outer_force_controller.controller, label: '', values: [ttc, ttca]}
      #     - {param: outer_force_controller.gamma_hat_initial, label: g, values: [0.01, 0.02]}
    report:
      figures:   # time_series, overlay (a state signal), metric_vs, inner_loop, estimate (gamma_hat)
        - {kind: metric_vs, metric: peak_error_pct, x: k_f}
    claims:
      - {kind: decreasing, metric: peak_error_pct, across: k_f, text: a higher gain tracks better}
      - {kind: below, metric: peak_error_pct, where: {k_f: 0.5}, value: 3.0,
         paper: {value: 2.5, bound: about}, text: at k_f = 0.5 below 3 % (the paper, about 2.5 %)}

A case is named by its axis values (``label`` + value per axis, joined by ``_``: ``kf0.5``);
a zipped axis names it by each of its parameters' values.
Every case's stage and controller configuration, and every claim's shape, is validated when
the file is loaded, so a bad value is reported before anything runs. A claim's optional
``paper`` says the claim is the paper's: the figure it reports (``about`` a value, or ``below``
it, in the claim metric's unit) or ``{stated: ...}``, a statement without a figure; its
optional ``why`` says why the model differs from the paper, where it does. The claim's own band
is what our model is expected to meet; the verdict compares with the paper
(sim_stage.experiments.claims). What the
claim kinds mean is sim_stage.experiments.claims; the backends are
sim_stage.experiments.offline_backend and sim_stage.experiments.ros_backend. No ROS imports.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from force_control.config import load_controller
from force_control.core.controller import ControllerConfig
from force_control.errors import ForceControlError
from force_control.pose_path_params import POSE_PATH, POSE_PATH_NODE, PosePathConfig
from sim_stage.arm.arm import ArmConfig
from sim_stage.arm.params import ARM as ARM_TABLE
from sim_stage.arm.params import NODE_NAME as ARM
from sim_stage.config_dir import default_config_dir
from sim_stage.graph.spec import CONTROLLER, GRAPH_FILE, STAGE, launch_nodes
from sim_stage.stage_config import StageConfig, load_stage

TOP_KEYS = {
    'description', 'notes', 'duration_s', 'params_files', STAGE, ARM, CONTROLLER, POSE_PATH_NODE, 'sweep', 'report',
    'claims',
}  # fmt: skip
# The simulated hardware an experiment runs on, and its graph: the 1-D stage, or the 6-joint arm
# (an experiment with a sim_arm section, or sweeping a sim_arm parameter); an arm experiment
# with a pose_path section (or sweeping a pose_path parameter) has the task node stream a path.
GRAPH_FILES = {STAGE: GRAPH_FILE, ARM: 'arm_graph.yaml'}
TASK_GRAPH_FILE = 'arm_polish_graph.yaml'
STAGE_PARAMS_FILE = 'jhu_stage.yaml'  # a stage experiment's params files when its file names none
FIGURE_KINDS = ('time_series', 'overlay', 'metric_vs', 'inner_loop', 'estimate')
SAFE_CASE_NAME = re.compile(r'[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,200}')
CASE_FILE = 'case.yaml'  # written beside a case's bag once the case has finished
CLAIM_KINDS = ('less', 'increasing', 'decreasing', 'near', 'below', 'above', 'ratio_at_least', 'first_order')
CLAIM_SELECTORS = ('where', 'lower', 'higher', 'numerator', 'denominator')  # each a mapping: coordinate -> value(s)
PAPER_BOUNDS = ('about', 'below')  # the paper's figure is approximate, or an upper bound
VALUE_CLAIM_KINDS = ('near', 'below', 'above')  # the claims a paper figure can go with


class ExperimentError(ForceControlError):
    """An experiment file is missing, malformed, or describes an invalid case."""


@dataclass(frozen=True)
class Axis:
    """One swept parameter: ``node.param`` and its values; ``key`` names it in claims and plots.

    ``also``: more (node, param) pairs set to the same value (an interface both ends must share);
    the axis is then named by its label.
    """

    node: str
    param: str
    label: str
    values: tuple[Any, ...]
    also: tuple[tuple[str, str], ...] = ()

    @property
    def key(self) -> str:
        return self.label.rstrip('_') if self.also else self.param.split('.')[-1]

    @property
    def targets(self) -> tuple[tuple[str, str], ...]:
        return ((self.node, self.param), *self.also)


@dataclass(frozen=True)
class Case:
    """One run of an experiment: its name, its axis values, and its parameter overrides."""

    name: str
    coords: Mapping[str, Any]
    stage: Mapping[str, Any]
    controller: Mapping[str, Any]
    task: Mapping[str, Any] = field(default_factory=dict)  # pose_path's, in an experiment with a task


@dataclass(frozen=True)
class Experiment:
    """One experiment file as loaded: what every case shares, the axes, the figures and claims."""

    name: str
    path: Path
    description: str
    duration_s: float
    params_files: tuple[Path, ...]
    stage: Mapping[str, Any]
    controller: Mapping[str, Any]
    axes: tuple[tuple[Axis, ...], ...]  # the product's dimensions; the axes of one go together (zip)
    report: Mapping[str, Any] = field(default_factory=dict)
    claims: tuple[Mapping[str, Any], ...] = ()
    config_dir: Path = field(default_factory=default_config_dir)
    notes: str = ''  # Markdown the report prints under the description: what the results mean
    simulator: str = STAGE  # the simulated hardware's node: sim_stage, or sim_arm (GRAPH_FILES)
    task: Mapping[str, Any] | None = None  # pose_path's section: the task node streams a path (None: no task)

    @property
    def graph_file(self) -> str:
        return TASK_GRAPH_FILE if self.task is not None else GRAPH_FILES[self.simulator]

    def cases(self) -> list[Case]:
        """The Cartesian product of the axes, in file order (the first axis varies slowest); the
        axes of a zip take their i-th values together."""
        cases = []
        for picks in itertools.product(*(range(len(dimension[0].values)) for dimension in self.axes)):
            stage, controller, task = dict(self.stage), dict(self.controller), dict(self.task or {})
            sections = {self.simulator: stage, CONTROLLER: controller, POSE_PATH_NODE: task}
            parts, coords = [], {}
            for dimension, i in zip(self.axes, picks, strict=True):
                for axis in dimension:
                    value = axis.values[i]
                    for node, param in axis.targets:
                        sections[node][param] = value
                    coords[axis.key] = value
                    parts.append(f'{axis.label}{value:g}' if isinstance(value, float) else f'{axis.label}{value}')
            cases.append(Case('_'.join(parts) or 'run', coords, stage, controller, task))
        return cases

    def swept(self) -> dict[tuple[str, str], Axis]:
        """Every (node, param) an axis sets, and the axis."""
        return {target: axis for dimension in self.axes for axis in dimension for target in axis.targets}

    def node_params_files(self) -> dict[str, tuple[Path, ...]]:
        """Per node, the params files in the order the graph gets them (graph.yaml's, then ours)."""
        nodes = launch_nodes('lockstep', self.config_dir, self.params_files, graph_file=self.graph_file)
        return {node.name: node.params_files for node in nodes}

    def graph_owned(self) -> dict[tuple[str, str], Any]:
        """The (node, param)s the graph sets itself in every case (its lockstep parameters), and
        their values: an experiment cannot set them."""
        nodes = launch_nodes('lockstep', self.config_dir, graph_file=self.graph_file)
        return {(node.name, name): value for node in nodes for name, value in node.parameters}

    def configs(self, case: Case) -> tuple[StageConfig, ControllerConfig]:
        """The stage and controller configuration of ``case``, exactly as the nodes build them
        (a stage experiment's; an arm experiment's is :meth:`arm_configs`)."""
        files = self.node_params_files()
        try:
            return (
                load_stage(files[STAGE], overrides=case.stage),
                load_controller(files[CONTROLLER], overrides=case.controller),
            )
        except ForceControlError as exc:  # a parameter error (ParamsError) or a stage error
            msg = f'{self.path}: case {case.name}: {exc}'
            raise ExperimentError(msg) from None

    def arm_configs(self, case: Case) -> tuple[ArmConfig, ControllerConfig]:
        """An arm experiment's arm and controller configuration of ``case``, as the nodes build them."""
        files = self.node_params_files()
        try:
            return (
                ARM_TABLE.load(files[ARM], overrides=case.stage),
                load_controller(files[CONTROLLER], overrides=case.controller),
            )
        except ForceControlError as exc:  # a parameter error (ParamsError) or a stage error
            msg = f'{self.path}: case {case.name}: {exc}'
            raise ExperimentError(msg) from None

    def task_config(self, case: Case) -> PosePathConfig:
        """An experiment's task node configuration of ``case`` (pose_path's), as the node builds it."""
        try:
            return POSE_PATH.load(self.node_params_files().get(POSE_PATH_NODE, ()), overrides=case.task)
        except ForceControlError as exc:
            msg = f'{self.path}: case {case.name}: {exc}'
            raise ExperimentError(msg) from None

    def dt_s(self, case: Case) -> float:
        """The sample period of ``case``'s simulated hardware (s)."""
        return (self.arm_configs(case) if self.simulator == ARM else self.configs(case))[0].dt_s

    def steps(self, dt_s: float) -> int:
        return round(self.duration_s / dt_s)


def case_dir(out_dir: Path, experiment: Experiment, case: Case) -> Path:
    """Where the node-graph backend puts a case's bag: ``OUT/<experiment>/<case>/``."""
    return out_dir / experiment.name / case.name


def case_record(experiment: Experiment, case: Case) -> dict[str, Any]:
    """What a finished case's CASE_FILE says it ran: its axis values, overrides and length."""
    return {
        'experiment': experiment.name,
        'case': case.name,
        'coords': dict(case.coords),
        'samples': experiment.steps(experiment.dt_s(case)),
        'stage': dict(case.stage),
        'controller': dict(case.controller),
        **({'task': dict(case.task)} if experiment.task is not None else {}),
    }


def finished(out_dir: Path, experiment: Experiment, case: Case) -> bool:
    """The case's bag is complete and was run with the case's parameters and length (a run
    with other ``-p`` values, or another ``--duration``, is not this case)."""
    path = case_dir(out_dir, experiment, case) / CASE_FILE
    try:
        record = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    expected = case_record(experiment, case)
    return isinstance(record, dict) and all(record.get(key) == value for key, value in expected.items())


def experiments_dir(config_dir: Path | None = None) -> Path:
    return (config_dir or default_config_dir()) / 'experiments'


def available(config_dir: Path | None = None) -> list[str]:
    return sorted(p.stem for p in experiments_dir(config_dir).glob('*.yaml'))


def _mapping(value: object, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        msg = f'{where}: expected a mapping, got {type(value).__name__}'
        raise ExperimentError(msg)
    return dict(value)


def _list(value: object, where: str) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, list):
        msg = f'{where}: expected a list, got {type(value).__name__}'
        raise ExperimentError(msg)
    return value


def _claim(value: object, where: str) -> dict[str, Any]:
    """One claim of a file, its kind, case selectors and paper figure checked (not its meaning)."""
    claim = _mapping(value, where)
    if claim.get('kind') not in CLAIM_KINDS:
        msg = f'{where}: claim kind {claim.get("kind")!r}: expected one of {", ".join(CLAIM_KINDS)}'
        raise ExperimentError(msg)
    for key in CLAIM_SELECTORS:
        if key in claim:
            claim[key] = _mapping(claim[key], f'{where}.{key}')
    if 'paper' in claim:
        paper = _mapping(claim['paper'], f'{where}.paper')
        figure = paper.get('value')
        if set(paper) == {'stated'} and isinstance(paper['stated'], str) and paper['stated'].strip():
            pass  # the paper says so, without a figure: the claim itself is the paper's statement
        elif (
            set(paper) != {'value', 'bound'}
            or paper['bound'] not in PAPER_BOUNDS
            or isinstance(figure, bool)
            or not isinstance(figure, int | float)
            or not math.isfinite(figure)
        ):
            msg = (
                f'{where}.paper = {paper!r}: expected {{value: <number>, bound: {" | ".join(PAPER_BOUNDS)}}} '
                'or {stated: <what the paper says>}'
            )
            raise ExperimentError(msg)
        elif claim['kind'] not in VALUE_CLAIM_KINDS:
            msg = (
                f"{where}.paper: a figure belongs to a claim about each case's value "
                f'({", ".join(VALUE_CLAIM_KINDS)}), not to a {claim["kind"]!r} claim; give {{stated: ...}}'
            )
            raise ExperimentError(msg)
        claim['paper'] = paper
    if 'why' in claim and not isinstance(claim['why'], str):
        msg = f'{where}.why = {claim["why"]!r}: expected a sentence saying why the model differs from the paper'
        raise ExperimentError(msg)
    return claim


def parse_target(param: object, where: str) -> tuple[str, str]:
    """``node.param`` as (node, param); the node is sim_stage, sim_arm, outer_force_controller or pose_path."""
    node, _, short = str(param).partition('.')
    if node not in (STAGE, ARM, CONTROLLER, POSE_PATH_NODE) or not short:
        msg = (
            f'{where} = {param!r}: expected {STAGE}.<name>, {ARM}.<name>, {CONTROLLER}.<name> or '
            f'{POSE_PATH_NODE}.<name>'
        )
        raise ExperimentError(msg)
    return node, short


def _axis(axis: Mapping[str, Any], where: str) -> Axis:
    """One ``{param, label, values}`` entry of a file's sweep."""
    given = axis.get('param', '')
    names = given if isinstance(given, list) and given else [given]
    targets = [parse_target(param, f'{where}.param') for param in names]
    values = axis.get('values')
    if not isinstance(values, list) or not values:
        msg = f'{where}.values: expected a non-empty list'
        raise ExperimentError(msg)
    if len(targets) > 1 and not axis.get('label'):
        msg = f'{where} sets {len(targets)} parameters: give it a label to name it by'
        raise ExperimentError(msg)
    (node, short), *also = targets
    return Axis(node, short, str(axis.get('label', short.split('.')[-1])), tuple(values), tuple(also))


def zipped_axes(axes: list[Axis], where: str) -> tuple[Axis, ...]:
    """Axes whose values go together: as many values each."""
    lengths = {len(axis.values) for axis in axes}
    if len(lengths) > 1:
        counts = ', '.join(f'{axis.node}.{axis.param}: {len(axis.values)}' for axis in axes)
        msg = f'{where}: zipped axes need as many values each; got {counts}'
        raise ExperimentError(msg)
    return tuple(axes)


def check_axes(experiment: Experiment) -> None:
    """A parameter swept by two axes is an error (which axis would win?)."""
    seen: set[tuple[str, str]] = set()
    for dimension in experiment.axes:
        for axis in dimension:
            for node, param in axis.targets:
                if (node, param) in seen:
                    msg = f'{experiment.path}: {node}.{param} is swept by two axes'
                    raise ExperimentError(msg)
                seen.add((node, param))


def load_experiment(name: str, config_dir: Path | None = None) -> Experiment:
    """Experiment ``name`` (a file name in config/experiments, or a path to a YAML file)."""
    config_dir = config_dir or default_config_dir()
    path = Path(name) if name.endswith(('.yaml', '.yml')) else experiments_dir(config_dir) / f'{name}.yaml'
    if not path.is_file():
        msg = f'no experiment {name!r}: expected {path} (available: {", ".join(available(config_dir)) or "none"})'
        raise ExperimentError(msg)
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        msg = f'{path}: not valid YAML ({exc})'.replace('\n', ' ')
        raise ExperimentError(msg) from None
    except OSError as exc:
        msg = f'{path}: cannot read: {exc.strerror}'
        raise ExperimentError(msg) from None
    doc = _mapping(document, str(path))
    unknown = sorted(repr(key) for key in doc if key not in TOP_KEYS)
    if unknown:
        msg = f'{path}: unknown key(s) {", ".join(unknown)}; expected {", ".join(sorted(TOP_KEYS))}'
        raise ExperimentError(msg)
    duration = doc.get('duration_s', 20.0)
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not (0 < duration <= 1e5):
        msg = f'{path}: duration_s = {duration!r}: expected seconds in (0, 100000]'
        raise ExperimentError(msg)
    files = [_params_file(entry, path, config_dir) for entry in _list(doc.get('params_files'), f'{path}: params_files')]
    axes: list[tuple[Axis, ...]] = []
    for i, entry in enumerate(_list(doc.get('sweep'), f'{path}: sweep')):
        where = f'{path}: sweep[{i}]'
        mapping = _mapping(entry, where)
        if 'zip' not in mapping:
            axes.append((_axis(mapping, where),))
            continue
        if set(mapping) != {'zip'}:
            keys = ', '.join(sorted(map(str, mapping)))
            msg = f'{where}: a zip entry has one key, zip (a list of axes); got {keys}'
            raise ExperimentError(msg)
        zipped = _list(mapping['zip'], f'{where}.zip')
        if not zipped:
            msg = f'{where}.zip: expected a non-empty list of axes'
            raise ExperimentError(msg)
        members = [_axis(_mapping(a, f'{where}.zip[{j}]'), f'{where}.zip[{j}]') for j, a in enumerate(zipped)]
        axes.append(zipped_axes(members, where))
    report = _mapping(doc.get('report'), f'{path}: report')
    for figure in _list(report.get('figures'), f'{path}: report.figures'):
        kind = _mapping(figure, f'{path}: report.figures').get('kind')
        if kind not in FIGURE_KINDS:
            msg = f'{path}: figure kind {kind!r}: expected one of {", ".join(FIGURE_KINDS)}'
            raise ExperimentError(msg)
    claims = tuple(_claim(c, f'{path}: claims[{i}]') for i, c in enumerate(_list(doc.get('claims'), f'{path}: claims')))
    nodes = {node for dimension in axes for axis in dimension for node, _ in axis.targets}
    nodes |= set(doc) & {STAGE, ARM, POSE_PATH_NODE}
    if {STAGE, ARM} <= nodes:
        msg = f'{path}: sets both {STAGE} and {ARM} parameters; an experiment runs on one of them'
        raise ExperimentError(msg)
    simulator = ARM if ARM in nodes else STAGE
    task = POSE_PATH_NODE in nodes
    if task and simulator != ARM:
        msg = f'{path}: a {POSE_PATH_NODE} task needs the arm: give the experiment a {ARM} section'
        raise ExperimentError(msg)
    if 'params_files' not in doc and simulator == STAGE:
        # The stage simulated is the calibrated one, so its controller is told of it too (gamma
        # = 1/k): with the controller's defaults (no environment, gamma 0) TTC would be SPR.
        # `params_files: []` runs on the graph's files alone.
        files = [_params_file(STAGE_PARAMS_FILE, path, config_dir)]
    experiment = Experiment(
        name=path.stem,
        path=path,
        description=str(doc.get('description', '')),
        notes=str(doc.get('notes', '')),
        duration_s=float(duration),
        params_files=tuple(files),
        stage=_mapping(doc.get(simulator), f'{path}: {simulator}'),
        controller=_mapping(doc.get(CONTROLLER), f'{path}: {CONTROLLER}'),
        axes=tuple(axes),
        report=report,
        claims=claims,
        config_dir=config_dir,
        simulator=simulator,
        task=_mapping(doc.get(POSE_PATH_NODE), f'{path}: {POSE_PATH_NODE}') if task else None,
    )
    return checked(experiment)


def _params_file(entry: object, path: Path, config_dir: Path) -> Path:
    """The params file an experiment file at ``path`` names by ``entry``, in ``config_dir``."""
    if not isinstance(entry, str) or not entry:
        msg = f'{path}: params_files entry {entry!r}: expected the name of a params file in {config_dir}'
        raise ExperimentError(msg)
    file = config_dir / entry
    try:
        found = file.is_file()
    except OSError as exc:  # a name too long, a directory that cannot be searched
        msg = f'{path}: params file {entry!r}: {exc.strerror}'
        raise ExperimentError(msg) from None
    if not found:
        msg = f'{path}: params file {entry!r} not found in {config_dir}'
        raise ExperimentError(msg)
    return file


def checked(experiment: Experiment) -> Experiment:
    """``experiment`` once its axes, case names and every case's configuration are valid."""
    path = experiment.path
    check_axes(experiment)
    names = [case.name for case in experiment.cases()]
    for case_name in names:  # each names a directory of the run's output
        if not SAFE_CASE_NAME.fullmatch(case_name):
            msg = (
                f'{path}: case name {case_name!r} is not a plain directory name: give the sweep labels and '
                "values of letters, digits, '_', '.', '+' and '-'"
            )
            raise ExperimentError(msg)
    if len(set(names)) != len(names):
        msg = f'{path}: case names repeat ({names}); give the axes distinct labels'
        raise ExperimentError(msg)
    owned = experiment.graph_owned()
    for case in experiment.cases():
        for node, values in (
            (experiment.simulator, case.stage),
            (CONTROLLER, case.controller),
            (POSE_PATH_NODE, case.task),
        ):
            for param in values:
                if (node, param) in owned:
                    msg = f"{path}: {node}.{param} is the graph's own ({owned[node, param]!r} in every case)"
                    raise ExperimentError(msg)
        (experiment.arm_configs if experiment.simulator == ARM else experiment.configs)(case)
        if experiment.task is not None:
            experiment.task_config(case)
    return experiment

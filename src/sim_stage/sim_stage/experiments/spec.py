"""Named experiments (config/experiments/*.yaml): their cases, the offline backend, the claims.

An experiment file says which params files to start from, what to override for every case,
how long each case runs and which parameters to sweep (the cases are the Cartesian product
of the ``sweep`` axes). A user adds an experiment by writing such a file::

    description: TTC at 2 Hz for several force gains
    duration_s: 20.0
    params_files: [jhu_stage.yaml, sine_test.yaml]   # in config/, later files win
    sim_stage: {}                                    # overrides for every case
    outer_force_controller: {controller: ttc, reference.frequency_hz: 2.0}
    sweep:
      - {param: outer_force_controller.k_f, label: kf, values: [0.1, 0.2, 0.5]}
    report:
      figures:
        - {kind: metric_vs, metric: peak_error_pct, x: k_f}
    claims:
      - {kind: decreasing, metric: peak_error_pct, across: k_f, text: a higher gain tracks better}

A case is named by its axis values (``label`` + value per axis, joined by ``_``: ``kf0.5``).
Every case's stage and controller configuration is validated when the file is loaded, so a
bad value is reported before anything runs. No ROS imports: the node-graph backend is
sim_stage.experiments.ros_backend.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from force_control.bags.analysis import FIELD, RunData, run_metrics
from force_control.core.controller import ControllerConfig
from force_control.core.laws import CONTROLLERS
from force_control.errors import ForceControlError
from force_control.params import load_controller
from force_control.protocol import STATE_FIELDS
from sim_stage.graph.spec import CONTROLLER, STAGE, default_config_dir, launch_nodes
from sim_stage.offline import Scenario, Trajectories, simulate
from sim_stage.params import StageConfig, load_stage

TOP_KEYS = {'description', 'duration_s', 'params_files', STAGE, CONTROLLER, 'sweep', 'report', 'claims'}
FIGURE_KINDS = ('time_series', 'overlay', 'metric_vs')
SAFE_CASE_NAME = re.compile(r'[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,200}')
CASE_FILE = 'case.yaml'  # written beside a case's bag once the case has finished
CLAIM_KINDS = ('less', 'increasing', 'decreasing', 'near', 'below', 'ratio_at_least', 'first_order')


class ExperimentError(ForceControlError):
    """An experiment file is missing, malformed, or describes an invalid case."""


@dataclass(frozen=True)
class Axis:
    """One swept parameter: ``node.param`` and its values; ``key`` names it in claims and plots."""

    node: str
    param: str
    label: str
    values: tuple[Any, ...]

    @property
    def key(self) -> str:
        return self.param.split('.')[-1]


@dataclass(frozen=True)
class Case:
    """One run of an experiment: its name, its axis values, and its parameter overrides."""

    name: str
    coords: Mapping[str, Any]
    stage: Mapping[str, Any]
    controller: Mapping[str, Any]


@dataclass(frozen=True)
class Experiment:
    name: str
    path: Path
    description: str
    duration_s: float
    params_files: tuple[Path, ...]
    stage: Mapping[str, Any]
    controller: Mapping[str, Any]
    axes: tuple[Axis, ...]
    report: Mapping[str, Any] = field(default_factory=dict)
    claims: tuple[Mapping[str, Any], ...] = ()
    config_dir: Path = field(default_factory=default_config_dir)

    def cases(self) -> list[Case]:
        """The Cartesian product of the axes, in file order (the first axis varies slowest)."""
        cases = []
        for values in itertools.product(*(axis.values for axis in self.axes)):
            stage, controller = dict(self.stage), dict(self.controller)
            parts, coords = [], {}
            for axis, value in zip(self.axes, values, strict=True):
                (stage if axis.node == STAGE else controller)[axis.param] = value
                coords[axis.key] = value
                parts.append(f'{axis.label}{value:g}' if isinstance(value, float) else f'{axis.label}{value}')
            cases.append(Case('_'.join(parts) or 'run', coords, stage, controller))
        return cases

    def node_params_files(self) -> dict[str, tuple[Path, ...]]:
        """Per node, the params files in the order the graph gets them (graph.yaml's, then ours)."""
        return {node.name: node.params_files for node in launch_nodes('lockstep', self.config_dir, self.params_files)}

    def configs(self, case: Case) -> tuple[StageConfig, ControllerConfig]:
        """The stage and controller configuration of ``case``, exactly as the nodes build them."""
        files = self.node_params_files()
        try:
            return (
                load_stage(files[STAGE], overrides=case.stage),
                load_controller(files[CONTROLLER], overrides=case.controller),
            )
        except ForceControlError as exc:  # a parameter error (ParamsError) or a stage error
            msg = f'{self.path}: case {case.name}: {exc}'
            raise ExperimentError(msg) from None

    def steps(self, dt_s: float) -> int:
        return round(self.duration_s / dt_s)


def case_dir(out_dir: Path, experiment: Experiment, case: Case) -> Path:
    """Where the node-graph backend puts a case's bag: ``OUT/<experiment>/<case>/``."""
    return out_dir / experiment.name / case.name


def finished(out_dir: Path, experiment: Experiment, case: Case) -> bool:
    return (case_dir(out_dir, experiment, case) / CASE_FILE).is_file()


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
    files = []
    for entry in _list(doc.get('params_files'), f'{path}: params_files'):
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
        files.append(file)
    axes = []
    for i, entry in enumerate(_list(doc.get('sweep'), f'{path}: sweep')):
        axis = _mapping(entry, f'{path}: sweep[{i}]')
        param = str(axis.get('param', ''))
        node, _, short = param.partition('.')
        values = axis.get('values')
        if node not in (STAGE, CONTROLLER) or not short:
            msg = f'{path}: sweep[{i}].param = {param!r}: expected {STAGE}.<name> or {CONTROLLER}.<name>'
            raise ExperimentError(msg)
        if not isinstance(values, list) or not values:
            msg = f'{path}: sweep[{i}].values: expected a non-empty list'
            raise ExperimentError(msg)
        axes.append(Axis(node, short, str(axis.get('label', short.split('.')[-1])), tuple(values)))
    report = _mapping(doc.get('report'), f'{path}: report')
    for figure in _list(report.get('figures'), f'{path}: report.figures'):
        kind = _mapping(figure, f'{path}: report.figures').get('kind')
        if kind not in FIGURE_KINDS:
            msg = f'{path}: figure kind {kind!r}: expected one of {", ".join(FIGURE_KINDS)}'
            raise ExperimentError(msg)
    claims = tuple(_mapping(c, f'{path}: claims') for c in _list(doc.get('claims'), f'{path}: claims'))
    for claim in claims:
        if claim.get('kind') not in CLAIM_KINDS:
            msg = f'{path}: claim kind {claim.get("kind")!r}: expected one of {", ".join(CLAIM_KINDS)}'
            raise ExperimentError(msg)
    experiment = Experiment(
        name=path.stem,
        path=path,
        description=str(doc.get('description', '')),
        duration_s=float(duration),
        params_files=tuple(files),
        stage=_mapping(doc.get(STAGE), f'{path}: {STAGE}'),
        controller=_mapping(doc.get(CONTROLLER), f'{path}: {CONTROLLER}'),
        axes=tuple(axes),
        report=report,
        claims=claims,
        config_dir=config_dir,
    )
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
    for case in experiment.cases():
        experiment.configs(case)
    return experiment


# -- the offline backend ----------------------------------------------------------------------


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
    state[:, FIELD['gamma_hat_m_per_n']] = tr.gamma_hat[i]
    state[:, FIELD['mode']] = CONTROLLERS.index(sc.law.controller)
    state[:, FIELD['flags']] = tr.flags[i]
    state[:, FIELD['stop']] = tr.stop[i]
    return RunData(state, reference, {CONTROLLER: dict(controller)})


def run_offline(
    experiment: Experiment, progress: Callable[[int, int, float], None] | None = None
) -> tuple[list[Case], list[RunData]]:
    """Every case through the vectorised simulator, in one batch."""
    cases = experiment.cases()
    scenarios, values = [], []
    for case in cases:
        stage, controller = experiment.configs(case)
        scenarios.append(
            Scenario(
                law=controller.law,
                reference=controller.reference,
                plant=stage.plant,
                sensor=stage.sensor,
                duration_s=experiment.duration_s,
                dt_s=stage.dt_s,
                feedforward=controller.feedforward,
                limits=controller.limits,
                label=case.name,
            )
        )
        values.append(({'controller': controller.law.controller, 'k_f': controller.law.k_f}, controller.reference))
    tr = simulate(scenarios, progress=progress)
    return cases, [offline_run(tr, i, v, ref) for i, (v, ref) in enumerate(values)]


# -- claims -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Verdict:
    text: str
    holds: bool | None  # None: the data cannot decide it
    detail: str

    def sentence(self) -> str:
        verdict = {True: 'holds', False: 'does NOT hold', None: 'cannot be checked'}[self.holds]
        return f'{self.text}: {verdict} in our model ({self.detail}).'


def _select(
    cases: Sequence[Case], results: Sequence[Mapping[str, Any]], where: Mapping[str, Any]
) -> list[tuple[Case, Mapping[str, Any]]]:
    def matches(case: Case) -> bool:
        for key, wanted in where.items():
            allowed = wanted if isinstance(wanted, list) else [wanted]
            if case.coords.get(key) not in allowed:
                return False
        return True

    return [(c, r) for c, r in zip(cases, results, strict=True) if matches(c)]


def _value(result: Mapping[str, Any], metric: str) -> float:
    value = result.get(metric)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan


def evaluate_claim(claim: Mapping[str, Any], cases: Sequence[Case], results: Sequence[Mapping[str, Any]]) -> Verdict:
    """Check one claim of an experiment file against per-case metrics."""
    kind, metric = claim['kind'], str(claim.get('metric', 'peak_error_pct'))
    text = str(claim.get('text', f'{kind} {metric}'))
    chosen = _select(cases, results, _mapping(claim.get('where'), 'where'))
    if kind in ('increasing', 'decreasing'):
        across = str(claim['across'])
        series = sorted((c.coords[across], _value(r, metric)) for c, r in chosen)
        values = [v for _, v in series]
        ok = (
            all(b > a for a, b in itertools.pairwise(values))
            if kind == 'increasing'
            else all(b < a for a, b in itertools.pairwise(values))
        )
        shown = ', '.join(f'{x:g}: {v:.3g}' for x, v in series)
        return Verdict(text, ok if values else None, f'{metric} by {across}: {shown}')
    if kind == 'less':
        # every 'lower' case below every 'higher' case - of the same 'across' value if given
        pair_by = claim.get('across')
        lower = _select(cases, results, _mapping(claim.get('lower'), 'lower'))
        higher = _select(cases, results, _mapping(claim.get('higher'), 'higher'))
        margins = [
            _value(h, metric) - _value(r, metric)
            for c, r in lower
            for d, h in higher
            if pair_by is None or c.coords[str(pair_by)] == d.coords[str(pair_by)]
        ]
        if not margins:
            return Verdict(text, None, 'no pair of cases to compare')
        return Verdict(text, min(margins) > 0, f'{len(margins)} pairs, smallest margin {min(margins):.3g} points')
    if kind in ('near', 'below'):
        named = [(c.name, _value(r, metric)) for c, r in chosen]
        if not named:
            return Verdict(text, None, 'no such case')
        target = float(claim['value'])
        if kind == 'near':
            tolerance = float(claim['tolerance'])
            ok = all(abs(v - target) <= tolerance for _, v in named)
            bound = f'{target:g} +- {tolerance:g}'
        else:
            ok = all(v < target for _, v in named)
            bound = f'< {target:g}'
        shown = ', '.join(f'{name} {v:.3g}' for name, v in named)
        return Verdict(text, ok, f'{metric} {shown}; claim {bound}')
    if kind == 'ratio_at_least':
        top = [_value(r, metric) for _, r in _select(cases, results, _mapping(claim['numerator'], 'numerator'))]
        bottom = [_value(r, metric) for _, r in _select(cases, results, _mapping(claim['denominator'], 'denominator'))]
        if not top or not bottom:
            return Verdict(text, None, 'no such cases')
        ratio = min(top) / max(bottom)
        return Verdict(text, ratio >= float(claim['value']), f'ratio {ratio:.3g}, claim >= {claim["value"]}')
    # first_order: time constant close to 1 / (k k_f) for the cases with k_f <= max_k_f
    stiffness, tolerance = float(claim['stiffness_n_per_m']), float(claim.get('tolerance_pct', 10.0))
    limit = float(claim.get('max_k_f', math.inf))
    rows = []
    for case, result in chosen:
        k_f = float(case.controller.get('k_f', result.get('k_f') or math.nan))
        if k_f <= limit:
            expected = 1.0 / (stiffness * k_f)
            rows.append((k_f, _value(result, 'time_constant_s'), expected))
    if not rows:
        return Verdict(text, None, 'no step cases')
    worst = max(abs(tau / expected - 1.0) * 100.0 for _, tau, expected in rows)
    shown = ', '.join(f'k_f {k:g}: {tau:.3g} s vs {e:.3g} s' for k, tau, e in rows)
    return Verdict(text, worst <= tolerance, f'{shown}; worst {worst:.1f} % off, claim within {tolerance:g} %')


def evaluate(experiment: Experiment, cases: Sequence[Case], results: Sequence[Mapping[str, Any]]) -> list[Verdict]:
    return [evaluate_claim(claim, cases, results) for claim in experiment.claims]


def offline_metrics(experiment: Experiment) -> list[dict[str, Any]]:
    """The metrics of every case, offline (what the report compares the bags with)."""
    return [run_metrics(run) for run in run_offline(experiment)[1]]

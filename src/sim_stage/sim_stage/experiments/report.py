"""``force_experiment report``: a Markdown report with figures, built from the bags alone.

For each experiment: every case's bag (``BAGS/<experiment>/<case>/``) is analysed afresh,
the figures its file asks for are drawn from the bags' controller state, the table puts our
numbers beside the paper's where a claim of the file carries the paper's figure, each claim
gets a sentence saying whether it holds in our model and by how much, and the offline backend
is run for the same cases so that the report shows the largest disagreement between the two.
No ROS imports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from force_control.cli.common import format_value
from force_control_bags import plots
from force_control_bags.reader import open_bag
from force_control_bags.run import RunData, load_run
from sim_stage.experiments.bag_figures import analyse_case
from sim_stage.experiments.claims import evaluate, paper_column
from sim_stage.experiments.offline_backend import offline_metrics
from sim_stage.experiments.spec import Case, Experiment, ExperimentError, case_dir, finished
from sim_stage.experiments.tables import RESULT_COLUMNS, markdown_claims

# Metrics compared between the backends, and shown in the table when a case has them.
COMPARED = ('peak_error_pct', 'rms_error_pct', 'gamma_hat_steady_mean', 'time_constant_s', 'steady_error_pct')
LABELS = {
    'peak_error_pct': 'peak error (%)',
    'rms_error_pct': 'RMS error (%)',
    'time_constant_s': 'time constant (s)',
    'overshoot_pct': 'overshoot (%)',
    'steady_error_pct': 'steady error (%)',
    'true_peak_error_pct': 'peak error of the true force (%)',
    'velocity_error_peak_pct': 'peak velocity error (% of the reference)',
    'force_error_bound_ratio': 'peak error / (velocity error / k_f)',
    'gamma_hat_steady_mean': 'steady mean of gamma_hat (m/N)',
    'gamma_hat_error_pct': 'gamma_hat against the true 1/k (%)',
    'seen_compliance_m_per_n': 'compliance the law meets (m/N)',
    'gamma_hat_seen_error_pct': 'gamma_hat against the compliance the law meets (%)',
    'gamma_hat_ripple_pct': 'gamma_hat ripple (+-% of its mean)',
    'gamma_hat_settle_5pct_s': 'gamma_hat within 5 % of its steady mean (s)',
    'contact_events': 'contact events',
    'f_n': 'force (N)',
    'gamma_hat_m_per_n': 'gamma_hat (m/N)',
    'df_n': 'force error (N)',
}


def load_bags(bags_dir: Path, experiment: Experiment) -> tuple[list[Case], list[dict[str, Any]], list[RunData]]:
    """Every case's metrics and state, analysed afresh from its bag (never from a cached result)."""
    cases = experiment.cases()
    missing = [c.name for c in cases if not finished(bags_dir, experiment, c)]
    if missing:
        msg = (
            f'{experiment.name}: no finished bag for case(s) {", ".join(missing)} in '
            f'{bags_dir / experiment.name} with these parameters and duration; run: force_experiment run '
            f'{experiment.name} --backend ros (with the same -p, --sweep, --zip and --duration)'
        )
        raise ExperimentError(msg)
    bags = [open_bag(case_dir(bags_dir, experiment, c)) for c in cases]
    runs = [load_run(b) for b in bags]
    results = [analyse_case(b, experiment, c, run) for b, c, run in zip(bags, cases, runs, strict=True)]
    return cases, results, runs


def _select(cases: Sequence[Case], where: Mapping[str, Any]) -> list[int]:
    chosen = []
    for i, case in enumerate(cases):
        if all(case.coords.get(k) in (v if isinstance(v, list) else [v]) for k, v in where.items()):
            chosen.append(i)
    return chosen


def _label(case: Case, series: str | None) -> str:
    if series and series in case.coords:
        value = case.coords[series]
        return str(value).upper() if series == 'controller' else f'{series} = {value:g}'
    return case.name


def largest_disagreement(
    cases: Sequence[Case], ros: Sequence[Mapping[str, Any]], offline: Sequence[Mapping[str, Any]]
) -> tuple[float, str]:
    """The largest |ros - offline| over the compared metrics, and where it is."""
    worst, where = 0.0, 'none'
    for case, a, b in zip(cases, ros, offline, strict=True):
        for metric in COMPARED:
            x, y = a.get(metric), b.get(metric)
            if isinstance(x, float) and isinstance(y, float) and math.isfinite(x) and math.isfinite(y):
                if abs(x - y) >= worst:
                    worst, where = abs(x - y), f'{case.name} {metric}'
    return worst, where


def figures(
    experiment: Experiment,
    cases: Sequence[Case],
    results: Sequence[Mapping[str, Any]],
    runs: Sequence[RunData],
    out_dir: Path,
) -> list[tuple[str, Path]]:
    drawn = []
    for n, spec in enumerate(experiment.report.get('figures') or []):
        chosen = _select(cases, spec.get('where') or {})
        title = str(spec.get('title', experiment.description))
        path = out_dir / f'{experiment.name}_{n + 1}_{spec["kind"]}.png'
        series = spec.get('series')
        if spec['kind'] == 'time_series':
            plots.force_and_error(
                [(_label(cases[i], 'controller' if series is None else series), runs[i]) for i in chosen], path, title
            )
        elif spec['kind'] == 'inner_loop':
            plots.inner_loop([(_label(cases[i], series), runs[i]) for i in chosen], path, title)
        elif spec['kind'] == 'estimate':
            plots.estimate([(_label(cases[i], series), runs[i]) for i in chosen], path, title)
        elif spec['kind'] == 'overlay':
            signal = str(spec.get('signal', 'f_n'))
            plots.overlay(
                [(_label(cases[i], series), runs[i]) for i in chosen], signal, LABELS.get(signal, signal), path, title
            )
        else:
            metric, x = str(spec['metric']), str(spec['x'])
            # A swept text value (an interface) is a category: its place in the sweep's order.
            order = list(dict.fromkeys(cases[i].coords[x] for i in chosen))
            categories = [str(v) for v in order] if any(isinstance(v, str) for v in order) else []
            grouped: dict[str, list[tuple[float, float]]] = {}
            for i in chosen:
                value = results[i].get(metric)
                if isinstance(value, int | float) and math.isfinite(value):
                    key = str(cases[i].coords.get(series, '')).upper() if series else ''
                    at = order.index(cases[i].coords[x]) if categories else float(cases[i].coords[x])
                    grouped.setdefault(key, []).append((float(at), float(value)))
            plots.metric_vs(
                grouped, x, LABELS.get(metric, metric), path, title, bool(spec.get('log_x', False)), categories
            )
        drawn.append((title, path))
    return drawn


def experiment_section(experiment: Experiment, bags_dir: Path, out_dir: Path) -> list[str]:
    cases, results, runs = load_bags(bags_dir, experiment)
    offline = offline_metrics(experiment)
    lines = [
        f'## {experiment.name}',
        '',
        experiment.description + '.',
        '',
        f'{len(cases)} cases of {experiment.duration_s:g} s simulated, through the node graph '
        f'({experiment.simulator} in lockstep, outer_force_controller, '
        f'{"pose_path, " if experiment.task is not None else ""}bag_recorder); bags in '
        f'`{bags_dir / experiment.name}`.',
        '',
    ]
    if experiment.notes:
        lines += [experiment.notes.strip(), '']
    verdicts = evaluate(experiment, cases, results)
    if verdicts:  # the verdicts against the paper, as doc/experiments.md shows them; then how each was decided
        lines += [markdown_claims(verdicts), '', *(f'- {v.sentence()}' for v in verdicts), '']
    for title, path in figures(experiment, cases, results, runs, out_dir):
        lines += [f'![{title}]({path.name})', '']
    shown = [m for m in RESULT_COLUMNS if any(r.get(m) is not None for r in results)]
    papers = [paper_column(experiment, c) for c in cases]  # the paper's figures, from the claims
    paper = any(papers)
    header = ['case', *(LABELS[m] for m in shown), 'offline peak (%)'] + (['paper'] if paper else [])
    lines += ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for case, result, off, reported in zip(cases, results, offline, papers, strict=True):
        row = [case.name, *(format_value(result.get(m)) for m in shown), format_value(off.get('peak_error_pct'))]
        lines.append('| ' + ' | '.join(row + ([reported] if paper else [])) + ' |')
    worst, where = largest_disagreement(cases, results, offline)
    lines += ['', f'Largest disagreement between the node graph and the offline simulator: {worst:.3g} ({where}).', '']
    return lines


def build_report(experiments: Sequence[Experiment], bags_dir: Path, out_dir: Path) -> Path:
    """Write ``out_dir/report.md`` and its figures for ``experiments``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [
        '# Implicit force control: the experiments of Roy & Whitcomb (2002) on our model',
        '',
        f'Generated {datetime.now(tz=UTC):%Y-%m-%d %H:%M} UTC from the bags in `{bags_dir}` '
        "(every number below is computed from the recorded controller state). The paper's "
        'figures are read off its plots. A verdict compares with the paper: "holds" only where its '
        'statement is met (below its bound, or within 10 % of an "about" figure), else "not reproduced", '
        "with the reason; the model's own band beside it is a regression check. A claim of ours says "
        '"in the model".',
        '',
    ]
    for experiment in experiments:
        lines += experiment_section(experiment, bags_dir, out_dir)
    path = out_dir / 'report.md'
    path.write_text('\n'.join(lines))
    return path

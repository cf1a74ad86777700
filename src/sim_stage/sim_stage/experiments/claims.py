"""The claims of an experiment file: what each kind means, its verdict, and the paper's figure.

A claim compares per-case metrics (``run_metrics`` of a bag or of the offline backend) with a
band our model is expected to meet; where the paper reports a figure for it, the claim also
carries that (``paper: {value, bound}``), so the experiment files are the one place the paper's
outer-loop figures live. Kinds (``metric`` defaults to ``peak_error_pct``):

* ``less``: every ``lower`` case below every ``higher`` case (paired by ``across`` if given);
* ``increasing`` / ``decreasing``: the ``where`` cases, ordered by ``across``, strictly;
* ``near`` (``value`` +- ``tolerance``), ``below`` / ``above`` (strictly) ``value``: every
  ``where`` case;
* ``ratio_at_least``: smallest ``numerator`` case / largest ``denominator`` case >= ``value``;
* ``first_order``: step time constants within ``tolerance_pct`` of 1 / (k k_f), for the
  ``where`` cases with k_f <= ``max_k_f``.

The shape of a claim is checked when its file is loaded (sim_stage.experiments.spec). No ROS
imports.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sim_stage.experiments.spec import Case, Experiment

Results = Sequence[Mapping[str, Any]]
VALUE_KINDS = ('near', 'below', 'above')  # claims about each selected case's value: the paper column's


@dataclass(frozen=True)
class PaperFigure:
    """What the paper reports for a claim: about ``value``, or below it, in ``unit``."""

    value: float
    bound: str  # 'about' | 'below'
    unit: str

    def describe(self) -> str:
        """'~10 %', '<0.3 %': as the tables print it."""
        return f'{"<" if self.bound == "below" else "~"}{self.value:g}{" " + self.unit if self.unit else ""}'


def paper_figure(claim: Mapping[str, Any]) -> PaperFigure | None:
    """The paper's figure for ``claim``, if it carries one."""
    paper = claim.get('paper')
    if not isinstance(paper, Mapping):
        return None
    metric = str(claim.get('metric', 'peak_error_pct'))
    unit = '%' if metric.endswith('_pct') else 's' if metric.endswith('_s') else ''
    return PaperFigure(float(paper['value']), str(paper['bound']), unit)


@dataclass(frozen=True)
class Verdict:
    """Whether one claim holds in our model, and the numbers that decide it."""

    text: str
    holds: bool | None  # None: the data cannot decide it
    detail: str

    def sentence(self) -> str:
        verdict = {True: 'holds', False: 'does NOT hold', None: 'cannot be checked'}[self.holds]
        return f'{self.text}: {verdict} in our model ({self.detail}).'


def _matches(case: Case, where: Mapping[str, Any]) -> bool:
    return all(case.coords.get(key) in (v if isinstance(v, list) else [v]) for key, v in where.items())


def _select(cases: Sequence[Case], results: Results, where: Any) -> list[tuple[Case, Mapping[str, Any]]]:
    return [(c, r) for c, r in zip(cases, results, strict=True) if _matches(c, where or {})]


def _value(result: Mapping[str, Any], metric: str) -> float:
    value = result.get(metric)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan


def _monotonic(claim: Mapping[str, Any], text: str, cases: Sequence[Case], results: Results) -> Verdict:
    metric, across = str(claim.get('metric', 'peak_error_pct')), str(claim['across'])
    series = sorted((c.coords[across], _value(r, metric)) for c, r in _select(cases, results, claim.get('where')))
    values = [v for _, v in series]
    if claim['kind'] == 'increasing':
        ok = all(b > a for a, b in itertools.pairwise(values))
    else:
        ok = all(b < a for a, b in itertools.pairwise(values))
    shown = ', '.join(f'{x:g}: {v:.3g}' for x, v in series)
    return Verdict(text, ok if values else None, f'{metric} by {across}: {shown}')


def _less(claim: Mapping[str, Any], text: str, cases: Sequence[Case], results: Results) -> Verdict:
    # every 'lower' case below every 'higher' case - of the same 'across' value if given
    metric, pair_by = str(claim.get('metric', 'peak_error_pct')), claim.get('across')
    margins = [
        _value(h, metric) - _value(r, metric)
        for c, r in _select(cases, results, claim.get('lower'))
        for d, h in _select(cases, results, claim.get('higher'))
        if pair_by is None or c.coords[str(pair_by)] == d.coords[str(pair_by)]
    ]
    if not margins:
        return Verdict(text, None, 'no pair of cases to compare')
    return Verdict(text, min(margins) > 0, f'{metric}: {len(margins)} pairs, smallest margin {min(margins):.3g} points')


def _value_claim(claim: Mapping[str, Any], text: str, cases: Sequence[Case], results: Results) -> Verdict:
    metric = str(claim.get('metric', 'peak_error_pct'))
    named = [(c.name, _value(r, metric)) for c, r in _select(cases, results, claim.get('where'))]
    if not named:
        return Verdict(text, None, 'no such case')
    target = float(claim['value'])
    if claim['kind'] == 'near':
        tolerance = float(claim['tolerance'])
        ok, bound = all(abs(v - target) <= tolerance for _, v in named), f'{target:g} +- {tolerance:g}'
    elif claim['kind'] == 'below':
        ok, bound = all(v < target for _, v in named), f'< {target:g}'
    else:
        ok, bound = all(v > target for _, v in named), f'> {target:g}'
    shown = ', '.join(f'{name} {v:.3g}' for name, v in named)
    return Verdict(text, ok, f'{metric} {shown}; claim {bound}')


def _ratio(claim: Mapping[str, Any], text: str, cases: Sequence[Case], results: Results) -> Verdict:
    metric = str(claim.get('metric', 'peak_error_pct'))
    top = [_value(r, metric) for _, r in _select(cases, results, claim['numerator'])]
    bottom = [_value(r, metric) for _, r in _select(cases, results, claim['denominator'])]
    if not top or not bottom:
        return Verdict(text, None, 'no such cases')
    ratio = min(top) / max(bottom)
    return Verdict(text, ratio >= float(claim['value']), f'ratio {ratio:.3g}, claim >= {claim["value"]}')


def _first_order(claim: Mapping[str, Any], text: str, cases: Sequence[Case], results: Results) -> Verdict:
    # time constant close to 1 / (k k_f) for the cases with k_f <= max_k_f
    stiffness, tolerance = float(claim['stiffness_n_per_m']), float(claim.get('tolerance_pct', 10.0))
    limit = float(claim.get('max_k_f', math.inf))
    rows = []
    for case, result in _select(cases, results, claim.get('where')):
        k_f = float(case.controller.get('k_f', result.get('k_f') or math.nan))
        if k_f <= limit:
            rows.append((k_f, _value(result, 'time_constant_s'), 1.0 / (stiffness * k_f)))
    if not rows:
        return Verdict(text, None, 'no step cases')
    worst = max(abs(tau / expected - 1.0) * 100.0 for _, tau, expected in rows)
    shown = ', '.join(f'k_f {k:g}: {tau:.3g} s vs {e:.3g} s' for k, tau, e in rows)
    return Verdict(text, worst <= tolerance, f'{shown}; worst {worst:.1f} % off, claim within {tolerance:g} %')


EVALUATORS: dict[str, Callable[[Mapping[str, Any], str, Sequence[Case], Results], Verdict]] = {
    'less': _less,
    'increasing': _monotonic,
    'decreasing': _monotonic,
    'near': _value_claim,
    'below': _value_claim,
    'above': _value_claim,
    'ratio_at_least': _ratio,
    'first_order': _first_order,
}  # one per spec.CLAIM_KINDS (tested)


def evaluate_claim(claim: Mapping[str, Any], cases: Sequence[Case], results: Results) -> Verdict:
    """Check one claim of an experiment file against per-case metrics; the paper's figure is shown."""
    kind = claim['kind']
    text = str(claim.get('text', f'{kind} {claim.get("metric", "peak_error_pct")}'))
    verdict = EVALUATORS[kind](claim, text, cases, results)
    paper = paper_figure(claim)
    return Verdict(verdict.text, verdict.holds, f'{verdict.detail}; paper {paper.describe()}') if paper else verdict


def evaluate(experiment: Experiment, cases: Sequence[Case], results: Results) -> list[Verdict]:
    """Every claim of ``experiment``, in file order."""
    return [evaluate_claim(claim, cases, results) for claim in experiment.claims]


def paper_column(experiment: Experiment, case: Case) -> str:
    """The paper's figures for ``case`` (from the value claims that select it), for a table's 'paper' column.

    A peak-error figure is shown bare ('~10 %'); any other metric is named ('steady error <0.3 %').
    """
    shown = []
    for claim in experiment.claims:
        paper = paper_figure(claim)
        if paper and claim['kind'] in VALUE_KINDS and _matches(case, claim.get('where') or {}):
            metric = str(claim.get('metric', 'peak_error_pct'))
            name = '' if metric == 'peak_error_pct' else metric.removesuffix('_pct').replace('_', ' ') + ' '
            shown.append(name + paper.describe())
    return ', '.join(shown)

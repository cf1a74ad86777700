"""The claims of an experiment file: what each kind means, its verdict, and the paper's figure.

A claim compares per-case metrics (``run_metrics`` of a bag or of the offline backend) with a
band our model is expected to meet (the model's own expectation: a regression check). A claim
that is the paper's says so with ``paper:``: the figure it reports (``{value, bound}``: about a
value, or below it) or ``{stated: ...}`` for a statement without a figure; the experiment files
are the one place the paper's outer-loop figures live. The verdict compares with the paper:
"holds" only where the paper's statement is met - below its bound, or about its value (within
PAPER_ABOUT_TOLERANCE of it), or, for a statement, the claim itself - and "not reproduced" otherwise,
with both figures and the claim's ``why``, even where the model's own band is met. A claim
without ``paper:`` is ours, and holds or not "in the model". Kinds (``metric`` defaults to
``peak_error_pct``):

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

from sim_stage.calibration import PAPER_ABOUT_TOLERANCE
from sim_stage.experiments.spec import VALUE_CLAIM_KINDS, Case, Experiment

Results = Sequence[Mapping[str, Any]]


@dataclass(frozen=True)
class PaperFigure:
    """What the paper reports for a claim: about ``value``, or below it, in ``unit``."""

    value: float
    bound: str  # 'about' | 'below'
    unit: str

    def describe(self) -> str:
        """'~10 %', '<0.3 %': as the tables print it."""
        return f'{"<" if self.bound == "below" else "~"}{self.value:g}{" " + self.unit if self.unit else ""}'

    def met_by(self, values: Sequence[float]) -> bool | None:
        """Whether every one of ``values`` meets the paper's statement (None: no values)."""
        if not values:
            return None
        if self.bound == 'below':
            return all(v < self.value for v in values)
        return all(abs(v - self.value) <= PAPER_ABOUT_TOLERANCE * abs(self.value) for v in values)


def _unit(metric: str) -> str:
    return '%' if metric.endswith('_pct') else 's' if metric.endswith('_s') else ''


def paper_figure(claim: Mapping[str, Any]) -> PaperFigure | None:
    """The paper's figure for ``claim``, if it carries one."""
    paper = claim.get('paper')
    if not isinstance(paper, Mapping) or 'value' not in paper:
        return None
    return PaperFigure(float(paper['value']), str(paper['bound']), _unit(str(claim.get('metric', 'peak_error_pct'))))


def paper_says(claim: Mapping[str, Any]) -> str:
    """What the paper reports for ``claim``, as a table's 'paper' column: its figure ('~10 %'),
    its statement ('stated: ...'), or '' for a claim of ours."""
    paper = claim.get('paper')
    figure = paper_figure(claim)
    if figure is not None:
        return figure.describe()
    return f'stated: {paper["stated"]}' if isinstance(paper, Mapping) else ''


@dataclass(frozen=True)
class Outcome:
    """An evaluator's finding: the model's band met or not, how it was decided, our figures
    (``ours``, as a table shows them) and the values the paper's figure is compared with."""

    holds: bool | None  # None: the data cannot decide it
    detail: str
    ours: str
    values: tuple[float, ...] = ()


@dataclass(frozen=True)
class Verdict:
    """One claim against the paper (``reproduced``) and against the model's own band (``holds``)."""

    text: str
    holds: bool | None  # the model's band; None: the data cannot decide it
    detail: str  # how the band was decided
    ours: str = ''  # our figures, short
    paper: str = ''  # what the paper reports ('~10 %', 'stated: ...'); '' for a claim of ours
    reproduced: bool | None = None  # the paper's statement met; None for ours, or undecidable
    why: str = ''  # why the model differs from the paper, where it does

    @property
    def status(self) -> str:
        """'holds' / 'not reproduced' against the paper; '... in the model' for a claim of ours."""
        if not self.paper:
            return {True: 'holds in the model', False: 'does NOT hold in the model', None: 'cannot be checked'}[
                self.holds
            ]
        return {True: 'holds', False: 'not reproduced', None: 'cannot be checked'}[self.reproduced]

    def sentence(self) -> str:
        if not self.paper:
            return f'{self.text}: {self.status} (our claim; {self.detail}).'
        why = f'; {self.why}' if self.why and self.reproduced is not True else ''
        band = {True: 'met', False: 'NOT met', None: 'undecided'}[self.holds]
        return (
            f'{self.text}: {self.status} (paper {self.paper}, ours {self.ours}{why}; '
            f"the model's own band {band}: {self.detail})."
        )


def _matches(case: Case, where: Mapping[str, Any]) -> bool:
    return all(case.coords.get(key) in (v if isinstance(v, list) else [v]) for key, v in where.items())


def _select(cases: Sequence[Case], results: Results, where: Any) -> list[tuple[Case, Mapping[str, Any]]]:
    return [(c, r) for c, r in zip(cases, results, strict=True) if _matches(c, where or {})]


def _value(result: Mapping[str, Any], metric: str) -> float:
    value = result.get(metric)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan


def _monotonic(claim: Mapping[str, Any], cases: Sequence[Case], results: Results) -> Outcome:
    metric, across = str(claim.get('metric', 'peak_error_pct')), str(claim['across'])
    series = sorted((c.coords[across], _value(r, metric)) for c, r in _select(cases, results, claim.get('where')))
    values = [v for _, v in series]
    if claim['kind'] == 'increasing':
        ok = all(b > a for a, b in itertools.pairwise(values))
    else:
        ok = all(b < a for a, b in itertools.pairwise(values))
    shown = ', '.join(f'{x:g}: {v:.3g}' for x, v in series)
    unit = _unit(metric)
    ours = ', '.join(f'{v:.3g}' for v in values) + (f' {unit}' if unit else '')
    return Outcome(ok if values else None, f'{metric} by {across}: {shown}', ours)


def _less(claim: Mapping[str, Any], cases: Sequence[Case], results: Results) -> Outcome:
    # every 'lower' case below every 'higher' case - of the same 'across' value if given
    metric, pair_by = str(claim.get('metric', 'peak_error_pct')), claim.get('across')
    margins = [
        _value(h, metric) - _value(r, metric)
        for c, r in _select(cases, results, claim.get('lower'))
        for d, h in _select(cases, results, claim.get('higher'))
        if pair_by is None or c.coords[str(pair_by)] == d.coords[str(pair_by)]
    ]
    if not margins:
        return Outcome(None, 'no pair of cases to compare', '')
    smallest = f'smallest margin {min(margins):.3g} points'
    return Outcome(min(margins) > 0, f'{metric}: {len(margins)} pairs, {smallest}', smallest)


def _value_claim(claim: Mapping[str, Any], cases: Sequence[Case], results: Results) -> Outcome:
    metric = str(claim.get('metric', 'peak_error_pct'))
    named = [(c.name, _value(r, metric)) for c, r in _select(cases, results, claim.get('where'))]
    if not named:
        return Outcome(None, 'no such case', '')
    target = float(claim['value'])
    if claim['kind'] == 'near':
        tolerance = float(claim['tolerance'])
        ok, bound = all(abs(v - target) <= tolerance for _, v in named), f'{target:g} +- {tolerance:g}'
    elif claim['kind'] == 'below':
        ok, bound = all(v < target for _, v in named), f'< {target:g}'
    else:
        ok, bound = all(v > target for _, v in named), f'> {target:g}'
    shown = ', '.join(f'{name} {v:.3g}' for name, v in named)
    unit = _unit(metric)
    ours = ', '.join(f'{v:.3g}' for _, v in named) + (f' {unit}' if unit else '')
    return Outcome(ok, f'{metric} {shown}; claim {bound}', ours, tuple(v for _, v in named))


def _ratio(claim: Mapping[str, Any], cases: Sequence[Case], results: Results) -> Outcome:
    metric = str(claim.get('metric', 'peak_error_pct'))
    top = [_value(r, metric) for _, r in _select(cases, results, claim['numerator'])]
    bottom = [_value(r, metric) for _, r in _select(cases, results, claim['denominator'])]
    if not top or not bottom:
        return Outcome(None, 'no such cases', '')
    ratio = min(top) / max(bottom)
    return Outcome(ratio >= float(claim['value']), f'ratio {ratio:.3g}, claim >= {claim["value"]}', f'{ratio:.3g}x')


def _first_order(claim: Mapping[str, Any], cases: Sequence[Case], results: Results) -> Outcome:
    # time constant close to 1 / (k k_f) for the cases with k_f <= max_k_f
    stiffness, tolerance = float(claim['stiffness_n_per_m']), float(claim.get('tolerance_pct', 10.0))
    limit = float(claim.get('max_k_f', math.inf))
    rows = []
    for case, result in _select(cases, results, claim.get('where')):
        k_f = float(case.controller.get('k_f', result.get('k_f') or math.nan))
        if k_f <= limit:
            rows.append((k_f, _value(result, 'time_constant_s'), 1.0 / (stiffness * k_f)))
    if not rows:
        return Outcome(None, 'no step cases', '')
    worst = max(abs(tau / expected - 1.0) * 100.0 for _, tau, expected in rows)
    shown = ', '.join(f'k_f {k:g}: {tau:.3g} s vs {e:.3g} s' for k, tau, e in rows)
    return Outcome(
        worst <= tolerance,
        f'{shown}; worst {worst:.1f} % off, claim within {tolerance:g} %',
        f'worst {worst:.1f} % off',
    )


EVALUATORS: dict[str, Callable[[Mapping[str, Any], Sequence[Case], Results], Outcome]] = {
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
    """Check one claim of an experiment file against per-case metrics: against the paper where
    it is the paper's, and against the model's own band."""
    kind = claim['kind']
    text = str(claim.get('text', f'{kind} {claim.get("metric", "peak_error_pct")}'))
    outcome = EVALUATORS[kind](claim, cases, results)
    figure = paper_figure(claim)
    if figure is not None:
        reproduced = figure.met_by(outcome.values) if outcome.holds is not None else None
    else:
        reproduced = outcome.holds if paper_says(claim) else None  # a statement: the claim itself
    return Verdict(
        text, outcome.holds, outcome.detail, outcome.ours, paper_says(claim), reproduced, str(claim.get('why', ''))
    )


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
        if paper and claim['kind'] in VALUE_CLAIM_KINDS and _matches(case, claim.get('where') or {}):
            metric = str(claim.get('metric', 'peak_error_pct'))
            name = '' if metric == 'peak_error_pct' else metric.removesuffix('_pct').replace('_', ' ') + ' '
            shown.append(name + paper.describe())
    return ', '.join(shown)

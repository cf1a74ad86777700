"""The figures of force_bag and the experiment report, in the paper's style (matplotlib, PNG).

No ROS: every figure is drawn from runs laid out as the controller's state topic
(force_control.bags.analysis.RunData) or from per-case metrics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from force_control.bags.analysis import RunData

COLOURS = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown', 'tab:pink', 'tab:olive')


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    _pyplot().close(fig)
    return Path(path)


def force_and_error(runs: Sequence[tuple[str, RunData]], path: Path, title: str) -> Path:
    """The paper's Fig. 6 layout: reference and actual force over time, and the force error."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    drawn_reference = False
    for i, (label, run) in enumerate(runs):
        t = run.column('t_s')
        colour = COLOURS[i % len(COLOURS)]
        if not drawn_reference:
            top.plot(t, run.column('f_d_n'), label='reference $f_d$', color='black', linewidth=1.0)
            drawn_reference = True
        top.plot(
            t, run.column('f_n'), label=f'{label} $f$' if len(runs) > 1 else 'actual $f$', color=colour, linewidth=0.8
        )
        bottom.plot(t, run.column('df_n') * 1000.0, label=label, color=colour, linewidth=0.8)
    top.set_ylabel('force (N)')
    top.legend(loc='upper right', fontsize='small')
    top.set_title(title)
    bottom.set_ylabel('force error $f - f_d$ (mN)')
    bottom.set_xlabel('time (s)')
    if len(runs) > 1:
        bottom.legend(loc='upper right', fontsize='small')
    for axis in (top, bottom):
        axis.grid(True, alpha=0.3)
    return _save(fig, path)


def overlay(runs: Sequence[tuple[str, RunData]], signal: str, ylabel: str, path: Path, title: str) -> Path:
    """One state signal of several runs over time (step responses, gamma_hat per alpha, ...)."""
    plt = _pyplot()
    fig, axis = plt.subplots(figsize=(8, 4.5))
    for i, (label, run) in enumerate(runs):
        axis.plot(run.column('t_s'), run.column(signal), label=label, color=COLOURS[i % len(COLOURS)], linewidth=0.9)
    if signal == 'f_n' and runs:
        axis.plot(
            runs[0][1].column('t_s'),
            runs[0][1].column('f_d_n'),
            label='reference',
            color='black',
            linewidth=0.8,
            linestyle='--',
        )
    axis.set_xlabel('time (s)')
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize='small')
    return _save(fig, path)


def metric_vs(
    series: Mapping[str, Sequence[tuple[float, float]]],
    xlabel: str,
    ylabel: str,
    path: Path,
    title: str,
    log_x: bool = False,
) -> Path:
    """A metric against a swept value, one line per series (the paper's Fig. 7 for frequencies)."""
    plt = _pyplot()
    fig, axis = plt.subplots(figsize=(7, 4.5))
    for i, (label, points) in enumerate(series.items()):
        ordered = sorted(points)
        axis.plot(
            [p[0] for p in ordered],
            [p[1] for p in ordered],
            marker='o',
            label=label or None,
            color=COLOURS[i % len(COLOURS)],
        )
    if log_x:
        axis.set_xscale('log')
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.grid(True, alpha=0.3)
    if any(series):
        axis.legend()
    return _save(fig, path)

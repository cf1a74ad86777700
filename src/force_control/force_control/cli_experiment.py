"""``force_experiment``: run force-control experiments and check the stage calibration.

Sub-commands:

* ``sweep``: SPR/TTC/TTCA x reference frequencies on the sine test, offline (the vectorised
  simulator), one row per case with the peak and RMS relative force errors;
* ``calibrate``: re-derive config/jhu_stage.yaml's calibration and print the model's
  inner-loop figures beside the paper's.

Errors are one line on stderr and exit status 2; progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from force_control.analysis import steady_window, tracking_errors
from force_control.calibration import calibration_figures
from force_control.cli_common import UsageError, run_cli
from force_control.laws import CONTROLLERS
from force_control.offline import Scenario, simulate
from force_control.paper import sine_peak_error
from force_control.params import load_controller
from sim_stage.params import load_stage

DEFAULT_FREQUENCIES = '0.25,0.5,1,1.5,2,2.5,3'



def _controllers(text: str) -> list[str]:
    names = [name.strip() for name in text.split(',') if name.strip()]
    bad = [name for name in names if name not in CONTROLLERS]
    if bad or not names:
        msg = f'--controllers {text!r}: expected a comma-separated list of {", ".join(CONTROLLERS)}'
        raise UsageError(msg)
    return names


def _frequencies(text: str) -> list[float]:
    try:
        values = [float(item) for item in text.split(',') if item.strip()]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(f) and 0 < f <= 500 for f in values):
        msg = f'--frequencies {text!r}: expected comma-separated frequencies in (0, 500] Hz'
        raise UsageError(msg)
    return values


def _progress(done: int, total: int, elapsed_s: float, dt_s: float, cases: int) -> None:
    """Report on stderr once the work takes long enough to be worth watching."""
    if elapsed_s < 0.5 and done < total:
        return
    simulated = done * dt_s
    rate = simulated * cases / elapsed_s if elapsed_s > 0 else math.inf
    end = '\n' if done == total or not sys.stderr.isatty() else '\r'
    print(f'  simulated {simulated:.1f}/{total * dt_s:.1f} s of {cases} cases '
          f'({rate:,.0f} simulated s per s)', end=end, file=sys.stderr, flush=True)


def sweep_rows(
    params_files: Sequence[Path], controllers: Sequence[str], frequencies: Sequence[float],
    duration_s: float, show_progress: bool = False,
) -> list[dict[str, object]]:
    """One row per (controller, frequency) of the sine test, offline."""
    stage = load_stage(params_files)
    base = load_controller(params_files)
    reference = replace(base.reference, type='sine')
    scenarios = [
        Scenario(
            law=replace(base.law, controller=name),
            reference=replace(reference, frequency_hz=frequency),
            plant=stage.plant, sensor=stage.sensor, duration_s=duration_s, dt_s=stage.dt_s,
            feedforward=base.feedforward, label=f'{name}@{frequency:g}Hz',
        )
        for name in controllers
        for frequency in frequencies
    ]
    grid = np.arange(scenarios[0].steps, dtype=np.float64) * stage.dt_s
    for sc in scenarios:  # fail before simulating anything, not after
        steady_window(grid, sc.reference)

    def progress(done: int, total: int, elapsed: float) -> None:
        if show_progress:
            _progress(done, total, elapsed, stage.dt_s, len(scenarios))

    tr = simulate(scenarios, progress=progress)
    rows: list[dict[str, object]] = []
    for i, sc in enumerate(scenarios):
        errors = tracking_errors(tr.time_s, tr.measured_n[i], tr.desired_n[i], sc.reference)
        rows.append({
            'controller': sc.law.controller,
            'frequency_hz': sc.reference.frequency_hz,
            'peak_error_pct': errors.peak_error_pct,
            'rms_error_pct': errors.rms_error_pct,
            'gamma_hat_final': float(tr.gamma_hat[i, -1]),
            'window_start_s': errors.window_start_s,
        })
    return rows


def format_sweep(rows: Sequence[dict[str, object]]) -> str:
    """The sweep as an aligned text table with the paper's figure where it reports one."""
    lines = [f'{"controller":<10} {"f (Hz)":>7} {"peak %":>8} {"rms %":>8} {"gamma_hat":>10}  paper',
             '-' * 56]
    for row in rows:
        reported = sine_peak_error(str(row['controller']), float(row['frequency_hz']))  # type: ignore[arg-type]
        lines.append((
            f'{row["controller"]:<10} {row["frequency_hz"]:>7g} {row["peak_error_pct"]:>8.2f} '
            f'{row["rms_error_pct"]:>8.2f} {row["gamma_hat_final"]:>10.5f}  '
            f'{reported.describe() if reported else ""}'
        ).rstrip())
    return '\n'.join(lines)


def _cmd_sweep(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and 0 < args.duration <= 1e5):
        msg = f'--duration {args.duration!r}: expected seconds in (0, 100000]'
        raise UsageError(msg)
    rows = sweep_rows(args.params_file, _controllers(args.controllers),
                      _frequencies(args.frequencies), args.duration, show_progress=True)
    if args.json:
        print(json.dumps({'rows': rows}, indent=2))
    else:
        config = load_controller(args.params_file)
        ref, law = config.reference, config.law
        print(f'Sine test, f_d(t) = {ref.offset_n:g} + {ref.amplitude_n:g} sin(2 pi f t) N, '
              f'k_f = {law.k_f:g}, alpha = {law.alpha:g}, gamma = {law.gamma:.4g}, '
              f'{args.duration:g} s per case (offline).')
        print('Peak and RMS of f - f_d over the steady window, in % of the amplitude; '
              'paper = Roy & Whitcomb 2002.\n')
        print(format_sweep(rows))
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    figures = calibration_figures(load_stage(args.params_file))
    print(f'{"figure":<48} {"model":>10} {"unit":<5} {"holds":<6} paper')
    print('-' * 100)
    for fig in figures:
        verdict = 'info' if fig.holds is None else 'yes' if fig.holds else 'NO'
        print(f'{fig.name:<48} {fig.model:>10.4g} {fig.unit:<5} {verdict:<6} {fig.paper}')
    return 0 if all(fig.holds is not False for fig in figures) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='force_experiment',
        description='Run the implicit force control experiments of Roy & Whitcomb (2002) '
        'on the simulated stage, and check the stage calibration.',
    )
    sub = parser.add_subparsers(dest='command', required=True)
    params_help = ('ROS 2 params file (sim_stage and outer_force_controller sections); '
                   'repeat to overlay, later files win')
    sweep = sub.add_parser(
        'sweep', help='sine test: controllers x frequencies',
        description='f_d(t) = offset + amplitude sin(2 pi f t) for every controller and '
        'frequency; prints the peak and RMS force error over the steady window (whole '
        'periods in the second half of the run) in %% of the amplitude.',
    )
    sweep.add_argument('--backend', choices=('offline',), default='offline',
                       help='offline: the vectorised simulator (the node-graph backend is not built yet)')
    sweep.add_argument('--controllers', default=','.join(CONTROLLERS),
                       help='comma-separated subset of spr,ttc,ttca (default: all)')
    sweep.add_argument('--frequencies', default=DEFAULT_FREQUENCIES,
                       help=f'comma-separated reference frequencies in Hz (default {DEFAULT_FREQUENCIES})')
    sweep.add_argument('--duration', type=float, default=20.0,
                       help='simulated seconds per case (default 20)')
    sweep.add_argument('--params-file', type=Path, action='append', default=[], help=params_help)
    sweep.add_argument('--json', action='store_true',
                       help='print {"rows": [...]} as JSON instead of a table')
    sweep.set_defaults(run=_cmd_sweep)
    calibrate = sub.add_parser(
        'calibrate', help='re-derive the stage calibration',
        description='Simulate the paper\'s inner-loop and sensor checks on the stage and '
        'print each figure beside the paper\'s; exit 1 if a calibration target fails.',
    )
    calibrate.add_argument('--params-file', type=Path, action='append', default=[], help=params_help)
    calibrate.set_defaults(run=_cmd_calibrate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

"""``force_experiment``: run force-control experiments and check the stage calibration.

Sub-commands:

* ``list``: the named experiments of config/experiments/;
* ``run NAME [--backend ros|offline]``: every case of an experiment, through the real node
  graph (one bag per case) or the vectorised simulator; a table and the claims' verdicts;
* ``report NAME ... --out DIR``: Markdown and PNG figures from the bags of ``run --backend ros``;
* ``demo``: the three nodes in real time, TTCA on the default sine, a bag, its analysis and plot;
* ``sweep``: SPR/TTC/TTCA x reference frequencies on the sine test, offline, with ad-hoc axes;
* ``calibrate``: re-derive config/jhu_stage.yaml's calibration and print the model's
  inner-loop figures beside the paper's.

Errors are one line on stderr and exit status 2; progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from datetime import datetime
from pathlib import Path

import numpy as np

from force_control.bags.analysis import STATE_TOPIC, analyse, run_metrics
from force_control.cli.common import UsageError, format_value, run_cli
from force_control.core.laws import CONTROLLERS
from force_control.core.metrics import steady_window, tracking_errors
from force_control.params import load_controller
from sim_stage.calibration import calibration_figures
from sim_stage.experiments.paper import sine_peak_error
from sim_stage.experiments.report import build_report, load_bags
from sim_stage.experiments.spec import Case, Experiment, available, evaluate, load_experiment, run_offline
from sim_stage.graph.spec import CONTROLLER, RECORDER, default_config_dir
from sim_stage.offline import Scenario, simulate
from sim_stage.params import load_stage

DEFAULT_FREQUENCIES = '0.25,0.5,1,1.5,2,2.5,3'
RESULT_COLUMNS = (
    'peak_error_pct',
    'rms_error_pct',
    'time_constant_s',
    'overshoot_pct',
    'steady_error_pct',
    'gamma_hat_final',
    'gamma_hat_convergence_s',
    'contact_events',
)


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
    print(
        f'  simulated {simulated:.1f}/{total * dt_s:.1f} s of {cases} cases ({rate:,.0f} simulated s per s)',
        end=end,
        file=sys.stderr,
        flush=True,
    )


def sweep_rows(
    params_files: Sequence[Path],
    controllers: Sequence[str],
    frequencies: Sequence[float],
    duration_s: float,
    show_progress: bool = False,
) -> list[dict[str, object]]:
    """One row per (controller, frequency) of the sine test, offline."""
    stage = load_stage(params_files)
    base = load_controller(params_files)
    reference = replace(base.reference, type='sine')
    scenarios = [
        Scenario(
            law=replace(base.law, controller=name),
            reference=replace(reference, frequency_hz=frequency),
            plant=stage.plant,
            sensor=stage.sensor,
            duration_s=duration_s,
            dt_s=stage.dt_s,
            feedforward=base.feedforward,
            limits=base.limits,
            label=f'{name}@{frequency:g}Hz',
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
        rows.append(
            {
                'controller': sc.law.controller,
                'frequency_hz': sc.reference.frequency_hz,
                'peak_error_pct': errors.peak_error_pct,
                'rms_error_pct': errors.rms_error_pct,
                'gamma_hat_final': float(tr.gamma_hat[i, -1]),
                'window_start_s': errors.window_start_s,
            }
        )
    return rows


def format_sweep(rows: Sequence[dict[str, object]]) -> str:
    """The sweep as an aligned text table with the paper's figure where it reports one."""
    lines = [f'{"controller":<10} {"f (Hz)":>7} {"peak %":>8} {"rms %":>8} {"gamma_hat":>10}  paper', '-' * 56]
    for row in rows:
        reported = sine_peak_error(str(row['controller']), float(row['frequency_hz']))  # type: ignore[arg-type]
        lines.append(
            (
                f'{row["controller"]:<10} {row["frequency_hz"]:>7g} {row["peak_error_pct"]:>8.2f} '
                f'{row["rms_error_pct"]:>8.2f} {row["gamma_hat_final"]:>10.5f}  '
                f'{reported.describe() if reported else ""}'
            ).rstrip()
        )
    return '\n'.join(lines)


def _cmd_sweep(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and 0 < args.duration <= 1e5):
        msg = f'--duration {args.duration!r}: expected seconds in (0, 100000]'
        raise UsageError(msg)
    rows = sweep_rows(
        args.params_file,
        _controllers(args.controllers),
        _frequencies(args.frequencies),
        args.duration,
        show_progress=True,
    )
    if args.json:
        print(json.dumps({'rows': rows}, indent=2))
    else:
        config = load_controller(args.params_file)
        ref, law = config.reference, config.law
        print(
            f'Sine test, f_d(t) = {ref.offset_n:g} + {ref.amplitude_n:g} sin(2 pi f t) N, '
            f'k_f = {law.k_f:g}, alpha = {law.alpha:g}, gamma = {law.gamma:.4g}, '
            f'{args.duration:g} s per case (offline).'
        )
        print('Peak and RMS of f - f_d over the steady window, in % of the amplitude; paper = Roy & Whitcomb 2002.\n')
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


def _print_results(
    experiment: Experiment, cases: Sequence[Case], results: Sequence[dict[str, object]], backend: str
) -> None:
    metrics = [m for m in RESULT_COLUMNS if any(r.get(m) is not None for r in results)]
    rows = [[case.name, *(format_value(r.get(m)) for m in metrics)] for case, r in zip(cases, results, strict=True)]
    header = ['case', *metrics]
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(header)]
    print(f'{experiment.name}: {experiment.description} ({backend}, {experiment.duration_s:g} s per case)')
    print('  '.join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    for row in rows:
        print('  '.join(v.ljust(w) for v, w in zip(row, widths, strict=True)))
    verdicts = evaluate(experiment, cases, results)
    if verdicts:
        print()
    for verdict in verdicts:
        print(f'- {verdict.sentence()}')


def _experiment(args: argparse.Namespace) -> Experiment:
    experiment = load_experiment(args.name)
    if args.duration is not None:
        if not (math.isfinite(args.duration) and 0 < args.duration <= 1e5):
            msg = f'--duration {args.duration!r}: expected seconds in (0, 100000]'
            raise UsageError(msg)
        experiment = replace(experiment, duration_s=args.duration)
    return experiment


def _cmd_list(args: argparse.Namespace) -> int:
    for name in available():
        experiment = load_experiment(name)
        print(f'{name:<20} {len(experiment.cases()):>3} cases x {experiment.duration_s:g} s  {experiment.description}')
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    experiment = _experiment(args)
    if args.jobs < 1 or args.jobs > 16:
        msg = f'--jobs {args.jobs}: expected 1 ... 16'
        raise UsageError(msg)
    started = time.monotonic()
    if args.backend == 'offline':
        cases = experiment.cases()
        dt_s = experiment.configs(cases[0])[0].dt_s

        def progress(done: int, total: int, elapsed: float) -> None:
            _progress(done, total, elapsed, dt_s, len(cases))

        cases, runs = run_offline(experiment, progress=progress)
        results = [run_metrics(run) for run in runs]
    else:
        from sim_stage.experiments.ros_backend import run_ros
        from sim_stage.graph.supervisor import stop_on_sigterm

        with stop_on_sigterm():
            ran = run_ros(
                experiment,
                args.out,
                jobs=args.jobs,
                rerun=args.rerun,
                composed=args.composed,
                report=lambda line: print(line, file=sys.stderr),
            )
        cases, results, _ = load_bags(args.out, experiment)
        simulated = len(ran) * experiment.duration_s
        wall = time.monotonic() - started
        print(
            f'{len(ran)} case(s) run in {wall:.0f} s ({simulated / wall:.2f}x real time overall, start-up '
            f'included); bags in {args.out / experiment.name}',
            file=sys.stderr,
        )
    if args.json:
        print(
            json.dumps(
                {
                    'experiment': experiment.name,
                    'backend': args.backend,
                    'cases': [{'case': c.name, **c.coords, **r} for c, r in zip(cases, results, strict=True)],
                }
            )
        )
    else:
        _print_results(experiment, cases, results, args.backend)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    path = build_report(args.names, args.bags, args.out)
    print(f'report: {path}')
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from force_control.bags.reader import open_bag
    from force_control.cli.bag import format_analysis, plot_run
    from sim_stage.graph.supervisor import Supervisor, stop_on_sigterm

    if not (math.isfinite(args.duration) and 1 <= args.duration <= 3600):
        msg = f'--duration {args.duration!r}: expected seconds in [1, 3600]'
        raise UsageError(msg)
    name = args.name or datetime.now().strftime('demo_%Y_%m_%d-%H_%M_%S')
    out = Path(args.out)
    bag_dir = out / name
    if bag_dir.exists():
        msg = f'{bag_dir} exists already: pick another --name'
        raise UsageError(msg)
    config = default_config_dir()
    overlay = {RECORDER: {'output_dir': str(out.resolve()), 'bag_name': name}, CONTROLLER: {'controller': 'ttca'}}
    print(
        f'Starting bag_recorder, outer_force_controller (TTCA, sine test) and sim_stage in real time '
        f'(logs in {out / ".logs" / name}):'
    )
    with (
        stop_on_sigterm(),
        Supervisor(
            'realtime', out / '.logs' / name, params_files=[config / 'sine_test.yaml'], overlay=overlay
        ) as graph,
    ):
        graph.start(progress=lambda line: print(f'  {line}', flush=True))
        began = time.monotonic()
        while (elapsed := time.monotonic() - began) < args.duration:
            graph.check_alive()
            graph.spin_for(min(1.0, args.duration - elapsed))
            written = graph.recorder_status()['messages']
            print(
                f'  {time.monotonic() - began:4.0f}/{args.duration:g} s: '
                f'{written.get(STATE_TOPIC, 0)} controller cycles recorded',
                flush=True,
            )
        codes = graph.stop()
    if any(code not in (0, None) for code in codes):
        msg = f'a node exited with status {codes} (logs in {out / ".logs" / name})'
        raise UsageError(msg)
    bag = open_bag(bag_dir)
    print()
    print(format_analysis(analyse(bag)))
    plot = out / f'{name}.png'
    plot_run(bag, plot)
    print(f"""
bag:  {bag_dir}
plot: {plot}

Look at it:   .venv/bin/force_bag info {bag_dir}
              .venv/bin/force_bag analyse {bag_dir} --plot fig6.png
Run the nodes yourself (three shells; see README "Running the nodes"):
  .venv/bin/sim_stage --ros-args --params-file config/jhu_stage.yaml --params-file config/sine_test.yaml
  .venv/bin/outer_force_controller --ros-args --params-file config/outer_force_controller.yaml
  .venv/bin/force_param set /outer_force_controller controller ttc
On a full ROS 2 install: ros2 launch sim_stage force_graph.launch.py""")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='force_experiment',
        description='Run the implicit force control experiments of Roy & Whitcomb (2002) '
        'on the simulated stage, and check the stage calibration.',
    )
    sub = parser.add_subparsers(dest='command', required=True)
    listing = sub.add_parser(
        'list',
        help='the named experiments',
        description='The experiments of config/experiments/*.yaml: cases, duration per case, what each shows.',
    )
    listing.set_defaults(run=_cmd_list)
    run = sub.add_parser(
        'run',
        help='run an experiment through the node graph or offline',
        description='Run every case of a named experiment (config/experiments/NAME.yaml, or a path to '
        'a YAML file). --backend ros: each case through the real processes (sim_stage in lockstep, '
        'outer_force_controller, bag_recorder), one bag per case under OUT/NAME/CASE/, analysed from '
        'the bags; a rerun skips finished cases, and Ctrl-C leaves every finished case complete. '
        '--backend offline: the vectorised simulator. Prints one row per case and whether each of '
        "the experiment's claims holds.",
    )
    run.add_argument('name', help='experiment name (see: force_experiment list) or a YAML file')
    run.add_argument(
        '--backend',
        choices=('ros', 'offline'),
        default='offline',
        help='ros: the real node graph, with bags; offline: the vectorised simulator (default)',
    )
    run.add_argument('--out', type=Path, default=Path('bags'), help='where the bags go (default bags/)')
    run.add_argument(
        '--jobs', type=int, default=1, help='ros: cases run side by side, each on its own ROS domain (default 1)'
    )
    run.add_argument(
        '--duration', type=float, default=None, help="simulated seconds per case (default: the experiment's)"
    )
    run.add_argument('--rerun', action='store_true', help='ros: run finished cases again too')
    run.add_argument(
        '--composed',
        action='store_true',
        help='ros: the three nodes as one process (force_graph, '
        'one executor; several times faster), instead of one process per node',
    )
    run.add_argument('--json', action='store_true', help='print the results as one JSON object')
    run.set_defaults(run=_cmd_run)
    report = sub.add_parser(
        'report',
        help='a Markdown report with figures from the bags',
        description='Analyse the bags of `run --backend ros` afresh and write OUT/report.md with PNG '
        "figures in the paper's style, our numbers beside the paper's, a verdict per claim, and "
        'the largest disagreement with the offline simulator.',
    )
    report.add_argument('names', nargs='+', help='experiment names')
    report.add_argument('--out', type=Path, required=True, help='directory for report.md and the figures')
    report.add_argument('--bags', type=Path, default=Path('bags'), help='where the bags are (default bags/)')
    report.set_defaults(run=_cmd_report)
    demo = sub.add_parser(
        'demo',
        help='the graph in real time: TTCA on the sine test, a bag, its analysis and plot',
        description="Start bag_recorder, outer_force_controller (TTCA on the paper's sine test) and "
        'sim_stage as real processes in real time, record for --duration seconds, stop them all, '
        'then print force_bag analyse for the bag and write its plot.',
    )
    demo.add_argument('--duration', type=float, default=15.0, help='seconds of recording (default 15)')
    demo.add_argument('--out', type=Path, default=Path('bags'), help='where the bag goes (default bags/)')
    demo.add_argument('--name', default='', help='bag name (default demo_<date>-<time>)')
    demo.set_defaults(run=_cmd_demo)
    params_help = (
        'ROS 2 params file (sim_stage and outer_force_controller sections); repeat to overlay, later files win'
    )
    sweep = sub.add_parser(
        'sweep',
        help='sine test: controllers x frequencies',
        description='f_d(t) = offset + amplitude sin(2 pi f t) for every controller and '
        'frequency; prints the peak and RMS force error over the steady window (whole '
        'periods in the second half of the run) in %% of the amplitude.',
    )
    sweep.add_argument(
        '--backend',
        choices=('offline',),
        default='offline',
        help='offline: the vectorised simulator (for the node graph: run sine_sweep --backend ros)',
    )
    sweep.add_argument(
        '--controllers', default=','.join(CONTROLLERS), help='comma-separated subset of spr,ttc,ttca (default: all)'
    )
    sweep.add_argument(
        '--frequencies',
        default=DEFAULT_FREQUENCIES,
        help=f'comma-separated reference frequencies in Hz (default {DEFAULT_FREQUENCIES})',
    )
    sweep.add_argument('--duration', type=float, default=20.0, help='simulated seconds per case (default 20)')
    sweep.add_argument('--params-file', type=Path, action='append', default=[], help=params_help)
    sweep.add_argument('--json', action='store_true', help='print {"rows": [...]} as JSON instead of a table')
    sweep.set_defaults(run=_cmd_sweep)
    calibrate = sub.add_parser(
        'calibrate',
        help='re-derive the stage calibration',
        description="Simulate the paper's inner-loop and sensor checks on the stage and "
        "print each figure beside the paper's; exit 1 if a calibration target fails.",
    )
    calibrate.add_argument('--params-file', type=Path, action='append', default=[], help=params_help)
    calibrate.set_defaults(run=_cmd_calibrate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

"""``force_experiment``: run force-control experiments and check the stage calibration.

Sub-commands:

* ``list``: the named experiments of config/experiments/;
* ``run NAME [--backend ros|offline]``: every case of an experiment, through the real node
  graph (one bag per case) or the vectorised simulator; a table and the claims' verdicts;
* ``report NAME ... --out DIR``: Markdown and PNG figures from the bags of ``run --backend ros``;
* ``demo``: the three nodes in real time, TTCA on the default sine, a bag, its analysis and plot
  (``--arm``: the simulated 6-joint arm's graph);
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
from pathlib import Path

from force_control.cli.common import UsageError, run_cli
from force_control.core.laws import CONTROLLERS
from force_control_bags.analysis import run_metrics
from force_control_bags.reader import open_bag
from force_control_bags.series import FORMATS, bag_series, require_format, write_series
from sim_stage.calibration import calibration_figures
from sim_stage.experiments.offline_backend import run_offline
from sim_stage.experiments.overrides import with_overrides
from sim_stage.experiments.report import build_report, load_bags
from sim_stage.experiments.spec import Experiment, available, case_dir, load_experiment
from sim_stage.experiments.sweep import sine_sweep, sweep_rows
from sim_stage.experiments.tables import format_calibration, format_results, format_sweep, progress_printer
from sim_stage.stage_config import load_stage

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


def _cmd_sweep(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and 0 < args.duration <= 1e5):
        msg = f'--duration {args.duration!r}: expected seconds in (0, 100000]'
        raise UsageError(msg)
    experiment = _adjusted(
        sine_sweep(args.params_file, _controllers(args.controllers), _frequencies(args.frequencies), args.duration),
        args,
    )
    cases = experiment.cases()
    dt_s = experiment.configs(cases[0])[0].dt_s
    rows = sweep_rows(experiment, progress=progress_printer(dt_s, len(cases)))
    files = [str(path) for path in experiment.params_files]
    print(json.dumps({'params_files': files, 'rows': rows}, indent=2) if args.json else format_sweep(experiment, rows))
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    figures = calibration_figures(load_stage(args.params_file))
    print(format_calibration(figures))
    return 0 if all(fig.holds is not False for fig in figures if fig.fit) else 1


def _adjusted(experiment: Experiment, args: argparse.Namespace) -> Experiment:
    """``experiment`` with the command line's -p, --sweep and --zip."""
    return with_overrides(experiment, args.param, args.sweep, args.zip)


def _experiment(args: argparse.Namespace, name: str) -> Experiment:
    experiment = _adjusted(load_experiment(name), args)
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
    experiment = _experiment(args, args.name)
    if args.series is not None:
        require_format(args.format)
    if args.plots is not None and experiment.task is None:
        msg = f'--plots: {experiment.name} has no pose_path task; --plots draws the path of each case that has one'
        raise UsageError(msg)
    if args.jobs < 1 or args.jobs > 16:
        msg = f'--jobs {args.jobs}: expected 1 ... 16'
        raise UsageError(msg)
    started = time.monotonic()
    if args.backend == 'offline':
        cases = experiment.cases()
        progress = progress_printer(experiment.dt_s(cases[0]), len(cases))
        wanted = args.series is not None or args.plots is not None
        cases, runs, series = run_offline(experiment, progress=progress, series=wanted)
        results = [run_metrics(run) for run in runs]
    else:
        from sim_stage.experiments.ros_backend import run_ros
        from sim_stage.graph.processes import stop_on_sigterm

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
        if args.series is not None or args.plots is not None:
            series = [bag_series(open_bag(case_dir(args.out, experiment, case))) for case in cases]
        simulated = len(ran) * experiment.duration_s
        wall = time.monotonic() - started
        print(
            f'{len(ran)} case(s) run in {wall:.0f} s ({simulated / wall:.2f}x real time overall, start-up '
            f'included); bags in {args.out / experiment.name}',
            file=sys.stderr,
        )
    if args.series is not None:
        for case, columns in zip(cases, series, strict=True):
            write_series(columns, args.series / f'{case.name}.{args.format}', args.format)
        print(f'time series of {len(cases)} case(s) in {args.series}/CASE.{args.format}', file=sys.stderr)
    if args.plots is not None:
        from sim_stage.experiments.demo import moving_columns, moving_pictures  # matplotlib: only here

        args.plots.mkdir(parents=True, exist_ok=True)
        for case, columns in zip(cases, series, strict=True):
            moved = moving_columns(columns)
            if isinstance(moved, str):
                print(f'{case.name}: {moved}', file=sys.stderr)
                continue
            moving_pictures(moved, args.plots / f'{experiment.name}_{case.name}.png', f'{experiment.name}: {case.name}')
        print(f'the path coloured by force error, and force in time, of each case in {args.plots}/', file=sys.stderr)
    if args.json:
        print(
            json.dumps(
                {
                    'experiment': experiment.name,
                    'backend': args.backend,
                    'params_files': [str(path) for path in experiment.params_files],
                    'cases': [{'case': c.name, **c.coords, **r} for c, r in zip(cases, results, strict=True)],
                }
            )
        )
    else:
        print(format_results(experiment, cases, results, args.backend))
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    path = build_report([_experiment(args, name) for name in args.names], args.bags, args.out)
    print(f'report: {path}')
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from sim_stage.experiments.demo import run_demo  # starts processes through rclpy: imported only here

    run_demo(args.duration, args.out, args.name, arm=args.arm, path=args.path)
    return 0


def _add_overrides(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        'parameters from the command line',
        'NODE is sim_stage (sim_arm for an arm experiment) or outer_force_controller, and any of '
        'its parameters but those the graph sets itself (mode): each case starts its nodes, so a '
        'read-only one is set like the rest; values are typed as in a params file '
        '(an integer for a double is taken as that number, as the nodes take it) and checked '
        'before anything runs.',
    )
    group.add_argument(
        '-p',
        '--param',
        action='append',
        default=[],
        metavar='NODE.PARAM:=VALUE',
        help='set a parameter for every case (repeatable), e.g. -p outer_force_controller.k_f:=0.3',
    )
    group.add_argument(
        '--sweep',
        action='append',
        default=[],
        metavar='NODE.PARAM=V1,V2,...',
        help="an axis of the product (repeatable); replaces the values of the experiment's own axis "
        'for that parameter, e.g. --sweep outer_force_controller.k_f=0.1,0.2,0.5',
    )
    group.add_argument(
        '--zip',
        action='append',
        default=[],
        metavar='NODE.PARAM=V1,V2,...',
        help='the --zip options together make one axis whose parameters take their i-th values '
        'together (as many values each), e.g. --zip outer_force_controller.controller=ttc,ttca '
        '--zip outer_force_controller.gamma_hat_initial=0.01,0.02',
    )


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
    run.add_argument(
        '--series',
        type=Path,
        metavar='DIR',
        help="also write each case's time series to DIR/CASE.FORMAT, the columns of force_bag export "
        '(ros: exported from its bag)',
    )
    run.add_argument(
        '--plots',
        type=Path,
        metavar='DIR',
        help='an experiment with a pose_path task: draw each case to DIR/EXPERIMENT_CASE.png - '
        "the tool's path on the surface coloured by the force error, beside the force against time",
    )
    run.add_argument(
        '--format', choices=FORMATS, default='csv', help='of --series (default csv; parquet needs pyarrow)'
    )
    _add_overrides(run)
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
    report.add_argument(
        '--duration', type=float, default=None, help="simulated seconds per case, as given to run (default: the file's)"
    )
    _add_overrides(report)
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
    demo.add_argument(
        '--arm',
        action='store_true',
        help='the 6-joint simulated arm instead of the stage: sim_arm (MuJoCo, a UR5e-class URDF, a flange '
        'sensor, a 1e4 N/m plate) with the controller driving every joint (config/arm_graph.yaml, '
        'config/arm_joint_positions.yaml; TTCA on f_d = 10 + 5 sin(2 pi 0.5 t) N)',
    )
    demo.add_argument(
        '--path',
        choices=('line', 'circle', 'raster'),
        default='',
        help='with --arm: the task as well - pose_path streams this path on the plate (20 mm/s) from the '
        "controller's contact has settled while TTCA holds a constant 10 N (config/arm_polish_graph.yaml); "
        'writes a second picture, the path coloured by the force error',
    )
    demo.set_defaults(run=_cmd_demo)
    params_help = (
        'ROS 2 params file (sim_stage and outer_force_controller sections); repeat to overlay, later files win'
    )
    sweep = sub.add_parser(
        'sweep',
        help='sine test: controllers x frequencies',
        description='f_d(t) = offset + amplitude sin(2 pi f t) for every controller and '
        'frequency; prints the peak and RMS force error over the steady window (whole '
        'periods in the second half of the run) in % of the amplitude.',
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
    sweep.add_argument(
        '--params-file',
        type=Path,
        action='append',
        default=[],
        help=f"{params_help}. Default: the sine test's own, config/jhu_stage.yaml (the calibrated stage, "
        'gamma = 1/k) then config/sine_test.yaml; any --params-file replaces both, so name them '
        'first to overlay yours on them',
    )
    sweep.add_argument(
        '--json',
        action='store_true',
        help='print {"params_files": [...], "rows": [...]} as JSON instead of a table',
    )
    _add_overrides(sweep)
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

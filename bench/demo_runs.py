"""Benchmark: `make demo` (or `make demo-arm`) run again and again - how many runs end without a
safe stop and within the goal.

Runs ``force_experiment demo`` (the three nodes in real time, TTCA on the sine test, a bag)
--runs times in a row, each a fresh set of processes exactly as `make demo` starts them, and
reads each run's bag: a safe stop latched, the peak force error (% of the amplitude, over the
steady window) and the commands late for their tick (the stage's count). The goal of the
real-time work: 20 runs in a row, none with a safe stop, every peak error at most 1 %. A run
with a safe stop prints the controller's reason and the stage's worst tick delay that second
(the stage's own stall, or a sample path that stalled while the stage ran), and --keep DIR
keeps such runs' bags. Ctrl-C stops the run in progress and prints what the finished runs measured.

--arm runs `make demo-arm` instead (sim_arm, the controller driving every joint through
joint_positions). Its goal: every peak error within twice its lockstep twin's (the same
configuration through the arm's offline twin, which the lockstep graph equals to the bit,
simulated here in the same run) and no sample's error beyond three times the steady RMS (peak /
RMS at most 3: a late command's spike, not the tracking, sets a larger one). --load N runs N
busy-looping processes beside the graph, as other work on the machine does.

--path SHAPE runs `make demo-polish` instead (`force_experiment demo --arm --path SHAPE`: pose_path
streams the shape at 20 mm/s while TTCA holds 10 N), its figures from when the tool began to
move: the force error's RMS and peak (% of f_d) and the contacts lost. Its goal, the issue's for
sliding on a flat plate at 20 mm/s: RMS at most 2 %, peak at most 5 %, no contact lost.

--user NAME (run as root) measures, in the same run and round by round, the demo as that
normal user too, and as that user holding CAP_SYS_NICE (what an rtprio limit in
/etc/security/limits.d or a capability on the interpreter gives: doc/performance.md), each
started through setpriv(1). The user runs its own checkout's venv (--user-checkout DIR, default
this one; root's venv is often not the user's to run), which must be at the same commit.
The bench runs as a normal user too, measuring that user alone.

    .venv/bin/python bench/demo_runs.py [--runs 20] [--duration 15] [--arm | --path SHAPE] [--load N]
                                        [--keep DIR] [--json] [--user NAME [--user-checkout DIR]]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pwd
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from benchlib import machine_floor, private_ros_environment, run_main

from force_control_bags.analysis import SIMULATOR_LOOPS, analyse, diagnostic_statuses
from force_control_bags.reader import Bag, open_bag

BIN = Path(sys.executable).parent
PEAK_GOAL_PCT = 1.0
ARM_PEAK_OVER_TWIN = 2.0
ARM_PEAK_OVER_RMS = 3.0
MOVING_RMS_GOAL_PCT, MOVING_PEAK_GOAL_PCT = 2.0, 5.0


def stop_report(bag: Bag) -> dict[str, Any]:
    """The controller's first safe-stop message on the bag's /diagnostics, and the stage's worst
    tick delay (ms) reported in the same second or the next."""
    reason, stopped_s, delays = None, math.inf, []
    for reported_s, status in diagnostic_statuses(bag):
        values = {kv.key: kv.value for kv in status.values}
        if status.name == 'outer_force_controller' and reason is None and values.get('safe_stop', '0') != '0':
            reason, stopped_s = status.message, reported_s
        elif status.name in SIMULATOR_LOOPS and 'jitter_max_ms' in values:
            delays.append((reported_s, float(values['jitter_max_ms'])))
    around = [ms for at_s, ms in delays if stopped_s - 1.0 <= at_s <= stopped_s + 1.0]
    return {'stop_reason': reason, 'stage_worst_tick_delay_ms': max(around, default=None)}


def arm_twin(duration_s: float) -> dict[str, Any]:
    """The arm demo's configuration through the arm's offline twin (the lockstep graph, to the
    bit): its analysis, as a bag's."""
    from force_control.config import load_controller
    from force_control_bags.analysis import run_metrics
    from force_control_bags.run import FIELD, RunData
    from sim_stage.arm.offline import simulate_arm
    from sim_stage.arm.params import ARM as ARM_TABLE
    from sim_stage.arm.params import NODE_NAME as ARM
    from sim_stage.config_dir import default_config_dir
    from sim_stage.experiments.demo import demo_controller_overlay
    from sim_stage.graph.spec import CONTROLLER, launch_nodes

    files = {
        node.name: node.params_files
        for node in launch_nodes('lockstep', default_config_dir(), graph_file='arm_graph.yaml')
    }
    arm = ARM_TABLE.load(files[ARM])
    controller = load_controller(files[CONTROLLER], overrides=demo_controller_overlay())
    twin = simulate_arm(arm, controller, duration_s)
    controlled = [i for i, stamp in enumerate(twin.states[:, FIELD['stamp_s']]) if math.isfinite(stamp)]
    recorded = {
        'controller': controller.law.controller,
        'k_f': controller.law.k_f,
        'command_interface': 'joint_positions',
    }
    return run_metrics(RunData(twin.states[controlled], controller.reference, {CONTROLLER: recorded}))


@dataclass(frozen=True)
class Runner:
    """Who runs the demo: this process's user, or (``prefix``: setpriv) another one."""

    label: str
    bin_dir: Path = BIN
    prefix: tuple[str, ...] = ()
    uid: int | None = None
    env: dict[str, str] = field(default_factory=dict)


def this_user() -> Runner:
    return Runner(pwd.getpwuid(os.geteuid()).pw_name)


def other_user(name: str, checkout: Path | None, nice: bool) -> Runner:
    """The demo as the user ``name`` (with CAP_SYS_NICE if ``nice``), from ``checkout``'s venv;
    ValueError naming the remedy if that cannot be done."""
    try:
        user = pwd.getpwnam(name)
    except KeyError:
        raise ValueError(f'--user {name}: no such user') from None
    if user.pw_uid == 0:
        raise ValueError(f'--user {name}: expected a normal (non-root) user')
    if os.geteuid() != 0:
        raise ValueError(f'--user {name} needs root (setpriv); run the bench as {name} to measure that user alone')
    bin_dir = BIN if checkout is None else checkout.resolve() / '.venv' / 'bin'
    caps = ('--inh-caps=+sys_nice', '--ambient-caps=+sys_nice') if nice else ()
    prefix = ('setpriv', f'--reuid={user.pw_uid}', f'--regid={user.pw_gid}', '--init-groups', *caps, '--')
    runner = Runner(f'{name}+CAP_SYS_NICE' if nice else name, bin_dir, prefix, user.pw_uid, {'HOME': user.pw_dir})
    probe = [*prefix, str(bin_dir / 'python'), '-c', 'import force_control, sim_stage']
    tried = subprocess.run(probe, capture_output=True, text=True, check=False)
    if tried.returncode != 0:
        why = (tried.stderr.strip().splitlines() or [f'exit {tried.returncode}'])[-1]
        raise ValueError(
            f'--user {name} cannot run {bin_dir / "python"} ({why}): clone the project as {name}, '
            f'`make venv` there, and pass --user-checkout DIR'
        )
    return runner


def one_run(out: Path, index: int, duration_s: float, arm: bool, runner: Runner, path: str = '') -> dict[str, Any]:
    """One `force_experiment demo` (``arm``: ``--arm``; ``path``: ``--arm --path``) into ``out`` as
    ``runner``; its bag's figures."""
    name = f'run_{index:02d}'
    if runner.uid is not None:
        os.chown(out, runner.uid, -1)
    began = time.monotonic()
    done = subprocess.run(
        [*runner.prefix, str(runner.bin_dir / 'force_experiment'), 'demo', '--duration', str(duration_s)]
        + ['--out', str(out), '--name', name]
        + (['--arm'] if arm or path else [])
        + (['--path', path] if path else []),
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, **runner.env, 'ROS_LOG_DIR': str(out / 'log')},
    )
    wall_s = time.monotonic() - began
    if done.returncode != 0:
        return {
            'run': index,
            'as': runner.label,
            'exit': done.returncode,
            'error': done.stderr.strip().splitlines()[-1:],
            'wall_s': wall_s,
        }
    bag = open_bag(out / name)
    metrics = analyse(bag)
    loop = metrics['loop']
    if path:
        from sim_stage.experiments.demo import moving_figures

        moving = moving_figures(bag)
        if isinstance(moving, str):
            metrics['peak_error_pct'] = metrics['rms_error_pct'] = None
            metrics['contact_losses'] = moving
        else:
            metrics['peak_error_pct'] = 100.0 * moving.peak_n / moving.desired_n
            metrics['rms_error_pct'] = 100.0 * moving.rms_n / moving.desired_n
            metrics['contact_losses'] = moving.contact_losses
    return {
        'run': index,
        'as': runner.label,
        'exit': 0,
        'wall_s': wall_s,
        'safe_stops': metrics['safety_stops'],
        'peak_error_pct': metrics['peak_error_pct'],
        'rms_error_pct': metrics['rms_error_pct'],
        'late_commands': loop.get('late_commands'),
        'coasted_ticks': loop.get('coasted_ticks'),
        'ticks': loop.get('ticks'),
        **({'path': path, 'contact_losses': metrics['contact_losses']} if path else {}),
        **(stop_report(bag) if metrics['safety_stops'] else {}),
    }


def passed(row: dict[str, Any], twin_peak_pct: float | None) -> bool:
    """The stage's goal (peak at most 1 %), or with ``twin_peak_pct`` the arm's (peak within
    twice the twin's, peak / RMS at most 3)."""
    peak, rms = row.get('peak_error_pct'), row.get('rms_error_pct')
    if row['exit'] != 0 or row['safe_stops'] or peak is None:
        return False
    if row.get('path'):
        return bool(rms <= MOVING_RMS_GOAL_PCT and peak <= MOVING_PEAK_GOAL_PCT and row['contact_losses'] == 0)
    if twin_peak_pct is None:
        return bool(peak <= PEAK_GOAL_PCT)
    return bool(peak <= ARM_PEAK_OVER_TWIN * twin_peak_pct and rms and peak / rms <= ARM_PEAK_OVER_RMS)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=20, help='demo runs in a row (default 20)')
    parser.add_argument('--duration', type=float, default=15.0, help='seconds per run (default 15, as make demo)')
    parser.add_argument('--keep', type=Path, default=None, help='copy the bags of runs that fail into this folder')
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    parser.add_argument('--arm', action='store_true', help='`make demo-arm` (sim_arm) instead of `make demo`')
    parser.add_argument(
        '--path', choices=('line', 'circle', 'raster'), default='', help='`make demo-polish` with this path instead'
    )
    parser.add_argument('--load', type=int, default=0, help='busy-looping processes beside the graph (default 0)')
    parser.add_argument('--user', default=None, help='also run each round as this normal user, and with CAP_SYS_NICE')
    parser.add_argument('--user-checkout', type=Path, default=None, help="--user's checkout (default: this one)")
    args = parser.parse_args()
    if not 1 <= args.runs <= 1000:
        parser.error(f'--runs {args.runs}: expected 1 ... 1000')
    if not 0 <= args.load <= 64:
        parser.error(f'--load {args.load}: expected 0 ... 64')
    runners = [this_user()]
    if args.user is not None:
        try:
            runners += [other_user(args.user, args.user_checkout, nice) for nice in (False, True)]
        except ValueError as exc:
            parser.error(str(exc))
    private_ros_environment()
    twin = arm_twin(args.duration) if args.arm and not args.path else None
    twin_peak = None if twin is None else float(twin['peak_error_pct'])
    if twin is not None and not args.json:
        print(f'the lockstep twin: peak {twin["peak_error_pct"]:.3f} %, RMS {twin["rms_error_pct"]:.3f} %', flush=True)
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(args.load)]
    rows: list[dict[str, Any]] = []
    try:
        floor = machine_floor(15.0)
        rows = runs(args, twin_peak, runners)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    good = sum(passed(r, twin_peak) for r in rows)
    goal = (
        f'RMS within {MOVING_RMS_GOAL_PCT:g} % and peak within {MOVING_PEAK_GOAL_PCT:g} % of f_d while moving, '
        'no contact lost'
        if args.path
        else f"peak within {ARM_PEAK_OVER_TWIN:g}x the twin's {twin_peak:.3f} % and at most "
        f'{ARM_PEAK_OVER_RMS:g}x the RMS'
        if twin_peak is not None
        else f'within {PEAK_GOAL_PCT:g} %'
    )
    summaries = {r.label: summary([row for row in rows if row.get('as') == r.label], twin_peak) for r in runners}
    out = {
        'runs': len(rows),
        'passed': good,
        'arm': args.arm,
        'path': args.path,
        'load': args.load,
        'twin': twin,
        'peak_goal_pct': PEAK_GOAL_PCT,
        'floor': floor,
        'by_user': summaries,
        'rows': rows,
    }
    print(json.dumps(out))
    if not args.json:
        print()
        for label, figures in summaries.items():
            print(
                f'{label:>24}: {figures["passed"]} of {figures["runs"]} within the goal; late commands '
                f'median {figures["late_pct_median"]:.1f} %, worst {figures["late_pct_max"]:.1f} %; '
                f'peak error median {figures["peak_pct_median"]:.3f} %, worst {figures["peak_pct_max"]:.3f} %'
            )
        print(
            f'\n{good} of {len(rows)} runs without a safe stop and {goal} '
            f'(goal: all of them: {"met" if good == len(rows) else "NOT met"}); load {args.load}; '
            f'floor ({floor["source"]}): {floor["late_over_1ms_pct"]:.2f} % of wake-ups more than 1 ms late'
        )
    return 0 if good == len(rows) else 1


def summary(rows: list[dict[str, Any]], twin_peak: float | None) -> dict[str, Any]:
    """One user's runs: how many passed, the late commands' share and the peak error (median, worst)."""
    counted = [r for r in rows if r.get('ticks') and r.get('late_commands') is not None]
    late = [100.0 * r['late_commands'] / r['ticks'] for r in counted]
    peaks = [r['peak_error_pct'] for r in rows if r.get('peak_error_pct') is not None]
    nan = math.nan
    return {
        'runs': len(rows),
        'passed': sum(passed(r, twin_peak) for r in rows),
        'safe_stops': sum(bool(r.get('safe_stops')) for r in rows),
        'late_pct_median': float(np.median(late)) if late else nan,
        'late_pct_max': max(late, default=nan),
        'peak_pct_median': float(np.median(peaks)) if peaks else nan,
        'peak_pct_max': max(peaks, default=nan),
    }


def runs(args: argparse.Namespace, twin_peak: float | None, runners: list[Runner]) -> list[dict[str, Any]]:
    """The demo --runs times for each runner, round by round; a row each (Ctrl-C: the finished ones)."""
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as workdir:
        os.chmod(workdir, 0o755)  # another user's run writes in a folder of its own inside
        try:
            for index in range(args.runs):
                for number, runner in enumerate(runners):
                    out = Path(workdir) / str(number)
                    out.mkdir(exist_ok=True)
                    row = one_run(out, index, args.duration, args.arm, runner, args.path)
                    rows.append(row)
                    bag = out / f'run_{index:02d}'
                    if args.keep is not None and not passed(row, twin_peak) and bag.exists():
                        shutil.copytree(bag, args.keep / f'{bag.name}_{number}', dirs_exist_ok=True)
                    if args.json:
                        continue
                    peak = row.get('peak_error_pct') or math.nan
                    rms = row.get('rms_error_pct') or math.nan
                    print(
                        f'run {index + 1:2d}/{args.runs} as {runner.label}: '
                        f'{"ok  " if passed(row, twin_peak) else "FAIL"} '
                        f'peak {peak:.3f} %, RMS {rms:.3f} %, safe stops {row.get("safe_stops")}, '
                        f'late {row.get("late_commands")} of {row.get("ticks")} ticks'
                        + (f', contacts lost {row.get("contact_losses")}' if args.path else ''),
                        flush=True,
                    )
                    if row.get('stop_reason'):
                        print(
                            f"        {row['stop_reason']}; the stage's worst tick delay then "
                            f'{row["stage_worst_tick_delay_ms"]} ms',
                            flush=True,
                        )
        except KeyboardInterrupt:
            print(f'interrupted after {len(rows)} runs', file=sys.stderr)
    return rows


if __name__ == '__main__':
    run_main(main)

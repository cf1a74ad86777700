"""Benchmark: `make demo` run again and again - how many runs end without a safe stop, within 1 %.

Runs ``force_experiment demo`` (the three nodes in real time, TTCA on the sine test, a bag)
--runs times in a row, each a fresh set of processes exactly as `make demo` starts them, and
reads each run's bag: a safe stop latched, the peak force error (% of the amplitude, over the
steady window) and the commands late for their tick (the stage's count). The goal of the
real-time work: 20 runs in a row, none with a safe stop, every peak error at most 1 %. A run
with a safe stop prints the controller's reason and the stage's worst tick delay that second
(the stage's own stall, or a sample path that stalled while the stage ran), and --keep DIR
keeps such runs' bags. Ctrl-C stops the run in progress and prints what the finished runs measured.

    .venv/bin/python bench/demo_runs.py [--runs 20] [--duration 15] [--keep DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchlib import machine_floor, private_ros_environment, run_main

from force_control_bags.analysis import analyse, diagnostic_statuses
from force_control_bags.reader import Bag, open_bag

BIN = Path(sys.executable).parent
PEAK_GOAL_PCT = 1.0


def stop_report(bag: Bag) -> dict[str, Any]:
    """The controller's first safe-stop message on the bag's /diagnostics, and the stage's worst
    tick delay (ms) reported in the same second or the next."""
    reason, stopped_s, delays = None, math.inf, []
    for reported_s, status in diagnostic_statuses(bag):
        values = {kv.key: kv.value for kv in status.values}
        if status.name == 'outer_force_controller' and reason is None and values.get('safe_stop', '0') != '0':
            reason, stopped_s = status.message, reported_s
        elif status.name == 'sim_stage: loop' and 'jitter_max_ms' in values:
            delays.append((reported_s, float(values['jitter_max_ms'])))
    around = [ms for at_s, ms in delays if stopped_s - 1.0 <= at_s <= stopped_s + 1.0]
    return {'stop_reason': reason, 'stage_worst_tick_delay_ms': max(around, default=None)}


def one_run(out: Path, index: int, duration_s: float) -> dict[str, Any]:
    """One `force_experiment demo` into ``out``; its bag's figures."""
    name = f'run_{index:02d}'
    began = time.monotonic()
    done = subprocess.run(
        [str(BIN / 'force_experiment'), 'demo', '--duration', str(duration_s), '--out', str(out), '--name', name],
        capture_output=True,
        text=True,
        check=False,
    )
    wall_s = time.monotonic() - began
    if done.returncode != 0:
        return {'run': index, 'exit': done.returncode, 'error': done.stderr.strip().splitlines()[-1:], 'wall_s': wall_s}
    bag = open_bag(out / name)
    metrics = analyse(bag)
    loop = metrics['loop']
    return {
        'run': index,
        'exit': 0,
        'wall_s': wall_s,
        'safe_stops': metrics['safety_stops'],
        'peak_error_pct': metrics['peak_error_pct'],
        'late_commands': loop.get('late_commands'),
        'ticks': loop.get('ticks'),
        **(stop_report(bag) if metrics['safety_stops'] else {}),
    }


def passed(row: dict[str, Any]) -> bool:
    peak = row.get('peak_error_pct')
    return row['exit'] == 0 and not row['safe_stops'] and peak is not None and peak <= PEAK_GOAL_PCT


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=20, help='demo runs in a row (default 20)')
    parser.add_argument('--duration', type=float, default=15.0, help='seconds per run (default 15, as make demo)')
    parser.add_argument('--keep', type=Path, default=None, help='copy the bags of runs that fail into this folder')
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    args = parser.parse_args()
    if not 1 <= args.runs <= 1000:
        parser.error(f'--runs {args.runs}: expected 1 ... 1000')
    private_ros_environment()
    floor = machine_floor(15.0)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as workdir:
        try:
            for index in range(args.runs):
                row = one_run(Path(workdir), index, args.duration)
                rows.append(row)
                bag = Path(workdir) / f'run_{index:02d}'
                if args.keep is not None and not passed(row) and bag.exists():
                    shutil.copytree(bag, args.keep / bag.name, dirs_exist_ok=True)
                if not args.json:
                    peak = row.get('peak_error_pct')
                    print(
                        f'run {index + 1:2d}/{args.runs}: {"ok  " if passed(row) else "FAIL"} '
                        f'peak {math.nan if peak is None else peak:.3f} %, safe stops {row.get("safe_stops")}, '
                        f'late {row.get("late_commands")} of {row.get("ticks")} ticks',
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
    good = sum(passed(r) for r in rows)
    out = {'runs': len(rows), 'passed': good, 'peak_goal_pct': PEAK_GOAL_PCT, 'floor': floor, 'rows': rows}
    print(json.dumps(out))
    if not args.json:
        print(
            f'\n{good} of {len(rows)} runs without a safe stop and within {PEAK_GOAL_PCT:g} % '
            f'(goal: all of 20 in a row: {"met" if good == len(rows) >= 20 else "NOT met"}); '
            f'floor ({floor["source"]}): {floor["late_over_1ms_pct"]:.2f} % of wake-ups more than 1 ms late'
        )
    return 0 if good == len(rows) else 1


if __name__ == '__main__':
    run_main(main)

"""Benchmark: `make demo` run again and again - how many runs end without a safe stop, within 1 %.

Runs ``force_experiment demo`` (the three nodes in real time, TTCA on the sine test, a bag)
--runs times in a row, each a fresh set of processes exactly as `make demo` starts them, and
reads each run's bag: a safe stop latched, the peak force error (% of the amplitude, over the
steady window) and the commands late for their tick (the stage's count). The goal of the
real-time work: 20 runs in a row, none with a safe stop, every peak error at most 1 %.
Ctrl-C stops the run in progress and prints what the finished runs measured.

    .venv/bin/python bench/demo_runs.py [--runs 20] [--duration 15] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchlib import machine_floor, private_ros_environment

from force_control.bags.analysis import analyse
from force_control.bags.reader import open_bag

BIN = Path(sys.executable).parent
PEAK_GOAL_PCT = 1.0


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
    metrics = analyse(open_bag(out / name))
    loop = metrics['loop']
    return {
        'run': index,
        'exit': 0,
        'wall_s': wall_s,
        'safe_stops': metrics['safety_stops'],
        'peak_error_pct': metrics['peak_error_pct'],
        'late_commands': loop.get('late_commands'),
        'ticks': loop.get('ticks'),
    }


def passed(row: dict[str, Any]) -> bool:
    peak = row.get('peak_error_pct')
    return row['exit'] == 0 and not row['safe_stops'] and peak is not None and peak <= PEAK_GOAL_PCT


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=20, help='demo runs in a row (default 20)')
    parser.add_argument('--duration', type=float, default=15.0, help='seconds per run (default 15, as make demo)')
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
                if not args.json:
                    peak = row.get('peak_error_pct')
                    print(
                        f'run {index + 1:2d}/{args.runs}: {"ok  " if passed(row) else "FAIL"} '
                        f'peak {math.nan if peak is None else peak:.3f} %, safe stops {row.get("safe_stops")}, '
                        f'late {row.get("late_commands")} of {row.get("ticks")} ticks',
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
    sys.exit(main())

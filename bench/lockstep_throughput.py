"""Benchmark: how many times real time the lockstep graph runs, engineered vs plain rclpy.

Runs sim_stage (lockstep), outer_force_controller and bag_recorder through the supervisor
for --simulated seconds of TTCA on the sine test and reports simulated seconds per wall
second of the stepping alone (from the release of the paused stage to the last state in the
bag), for the nodes' lean wait loop and, in the same run, for rclpy's executor
(FORCE_CONTROL_SPIN=executor). Repeats give percentiles.

    .venv/bin/python bench/lockstep_throughput.py [--simulated 10] [--repeats 3] [--no-baseline] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from force_control.bag_analysis import STATE_TOPIC
from force_control.supervisor import Supervisor

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def once(simulated_s: float, spin: str, workdir: Path) -> float:
    """Simulated seconds per wall second of one lockstep run."""
    os.environ['FORCE_CONTROL_SPIN'] = spin
    name = f'{spin}_{time.time_ns()}'
    steps = round(simulated_s * 1000)
    try:
        with Supervisor('lockstep', workdir / 'logs' / name, params_files=[CONFIG / 'sine_test.yaml'],
                        overlay={'sim_stage': {'hold_at_s': simulated_s},
                                 'bag_recorder': {'output_dir': str(workdir), 'bag_name': name}}) as graph:
            graph.start()
            began = time.monotonic()
            graph.wait_for_messages(STATE_TOPIC, steps, timeout_s=60 + 10 * simulated_s, poll_s=0.05)
            return simulated_s / (time.monotonic() - began)
    finally:
        del os.environ['FORCE_CONTROL_SPIN']


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--simulated', type=float, default=10.0, help='simulated seconds per run (default 10)')
    parser.add_argument('--repeats', type=int, default=3, help='runs per configuration (default 3)')
    parser.add_argument('--no-baseline', action='store_true', help='skip the plain-executor baseline')
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))
    spins = ['hot'] if args.no_baseline else ['hot', 'executor']
    rates: dict[str, list[float]] = {spin: [] for spin in spins}
    with tempfile.TemporaryDirectory() as workdir:
        for _ in range(args.repeats):
            for spin in spins:  # interleaved, so that both see the same machine
                rates[spin].append(once(args.simulated, spin, Path(workdir)))
    out: dict[str, Any] = {'simulated_s': args.simulated, 'repeats': args.repeats, 'x_real_time': {
        spin: {'p50': statistics.median(r), 'min': min(r), 'max': max(r)} for spin, r in rates.items()}}
    if len(spins) == 2:
        out['speed_up_p50'] = out['x_real_time']['hot']['p50'] / out['x_real_time']['executor']['p50']
    print(json.dumps(out))
    if not args.json:
        for spin, figures in out['x_real_time'].items():
            print(f'{spin:<10} {figures["p50"]:.2f}x real time (min {figures["min"]:.2f}, max {figures["max"]:.2f})')
        if 'speed_up_p50' in out:
            print(f'speed-up  {out["speed_up_p50"]:.2f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Benchmark: how many times real time the lockstep graph runs, engineered vs plain rclpy.

Runs sim_stage (lockstep), outer_force_controller and bag_recorder through the supervisor
for --simulated seconds of TTCA on the sine test and reports simulated seconds per wall
second of the stepping alone (from the release of the paused stage to the last state in the
bag), in three configurations measured in the same run: ``processes`` (one process per node,
each spun by force_control.ros.loop.HotLoop), ``composed`` (the three nodes in one process and one
HotLoop: the supervisor's composed option) and the baseline ``executor`` (one process per node
spun by rclpy's executor, FORCE_CONTROL_SPIN=executor). Repeats are interleaved, so that every
configuration sees the same machine; they give the median, min and max.

    .venv/bin/python bench/lockstep_throughput.py [--simulated 10] [--repeats 3] [--no-baseline] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from benchlib import machine_floor, private_ros_environment, run_main, spin_mode

from force_control_bags.run import STATE_TOPIC
from sim_stage.graph.supervisor import Supervisor

CONFIG = Path(__file__).resolve().parents[1] / 'config'


# The real-time work's goals (x real time, median): one process per node, and composed.
GOALS_X = {'processes': 3.0, 'composed': 10.0}
CONFIGURATIONS = {'processes': ('hot', False), 'composed': ('hot', True), 'executor': ('executor', False)}


def once(simulated_s: float, configuration: str, workdir: Path) -> float:
    """Simulated seconds per wall second of one lockstep run."""
    spin, composed = CONFIGURATIONS[configuration]
    name = f'{configuration}_{time.time_ns()}'
    steps = round(simulated_s * 1000)
    overlay = {'sim_stage': {'hold_at_s': simulated_s}, 'bag_recorder': {'output_dir': str(workdir), 'bag_name': name}}
    with (
        spin_mode(spin),
        Supervisor(
            'lockstep',
            workdir / 'logs' / name,
            params_files=[CONFIG / 'sine_test.yaml'],
            composed=composed,
            overlay=overlay,
        ) as graph,
    ):
        graph.start()
        began = time.monotonic()
        graph.wait_for_messages(STATE_TOPIC, steps, timeout_s=60 + 10 * simulated_s, poll_s=0.05)
        return simulated_s / (time.monotonic() - began)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--simulated', type=float, default=10.0, help='simulated seconds per run (default 10)')
    parser.add_argument('--repeats', type=int, default=3, help='runs per configuration (default 3)')
    parser.add_argument('--no-baseline', action='store_true', help='skip the plain-executor baseline')
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    args = parser.parse_args()
    private_ros_environment()
    floor = machine_floor(10.0)  # beside the figures: how loaded the machine is this run
    configurations = [c for c in CONFIGURATIONS if not (args.no_baseline and c == 'executor')]
    rates: dict[str, list[float]] = {c: [] for c in configurations}
    with tempfile.TemporaryDirectory() as workdir:
        for _ in range(args.repeats):
            for configuration in configurations:  # interleaved: all see the same machine
                rates[configuration].append(once(args.simulated, configuration, Path(workdir)))
    x = {c: {'p50': statistics.median(r), 'min': min(r), 'max': max(r)} for c, r in rates.items()}
    out: dict[str, Any] = {'simulated_s': args.simulated, 'repeats': args.repeats, 'x_real_time': x, 'floor': floor}
    if 'executor' in x:
        out['speed_up_p50_vs_executor'] = {c: x[c]['p50'] / x['executor']['p50'] for c in x if c != 'executor'}
    print(json.dumps(out))
    if not args.json:
        for configuration, figures in x.items():
            print(
                f'{configuration:<10} {figures["p50"]:.2f}x real time '
                f'(min {figures["min"]:.2f}, max {figures["max"]:.2f})'
            )
        for configuration, ratio in out.get('speed_up_p50_vs_executor', {}).items():
            print(f'{configuration:<10} {ratio:.2f}x the executor baseline')
        print(
            f'floor ({floor["source"]}, {floor["seconds"]:g} s): p50 {floor["p50_us"]:.0f} us, '
            f'{floor["late_over_1ms_pct"]:.2f} % of wake-ups more than 1 ms late'
        )
        for configuration, goal in GOALS_X.items():
            p50 = x[configuration]['p50']
            print(f'goal {configuration} >= {goal:g}x real time: {"met" if p50 >= goal else "NOT met"} ({p50:.2f}x)')
    return 0


if __name__ == '__main__':
    run_main(main)

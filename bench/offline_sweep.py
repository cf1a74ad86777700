"""Benchmark: the full offline sine sweep, vectorised vs the single-step API looped in Python.

The sweep is the paper's: SPR/TTC/TTCA x 0.25 ... 3 Hz (21 cases) x 20 s at 1 kHz on the
calibrated stage. Both ways run the same kernels; the vectorised simulator runs them in one
compiled loop, the baseline drives Plant, Sensor and ForceLaw one sample at a time from
Python, as a user writing their own loop would. Both are measured in this run and the ratio
printed; the machine is shared, so wall times are reported as percentiles over repeats.

    .venv/bin/python bench/offline_sweep.py [--repeats N] [--duration S] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from force_control.config import load_controller
from sim_stage.offline import simulate
from sim_stage.scenario import Scenario
from sim_stage.stage_config import load_stage
from sim_stage.stepwise import simulate_stepwise

CONFIG = Path(__file__).resolve().parents[1] / 'config'
FREQUENCIES = (0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


def scenarios(duration_s: float) -> list[Scenario]:
    files = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
    stage = load_stage(files)
    base = load_controller(files)
    return [
        Scenario(
            law=replace(base.law, controller=c),
            reference=replace(base.reference, frequency_hz=f),
            plant=stage.plant,
            sensor=stage.sensor,
            duration_s=duration_s,
            dt_s=stage.dt_s,
        )
        for c in ('spr', 'ttc', 'ttca')
        for f in FREQUENCIES
    ]


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--repeats', type=int, default=20, help='timed repeats of the vectorised sweep')
    parser.add_argument('--baseline-repeats', type=int, default=3, help='timed repeats of the stepwise loop')
    parser.add_argument('--duration', type=float, default=20.0, help='simulated seconds per case')
    parser.add_argument('--json', action='store_true', help='print the figures as one JSON object')
    args = parser.parse_args()
    cases = scenarios(args.duration)

    started = time.perf_counter()
    simulate(cases[:1])  # compile (or load the cache)
    first_call_s = time.perf_counter() - started

    vectorised = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        simulate(cases)
        vectorised.append(time.perf_counter() - started)
    stepwise = []
    for _ in range(args.baseline_repeats):
        started = time.perf_counter()
        for case in cases:
            simulate_stepwise(case)
        stepwise.append(time.perf_counter() - started)

    simulated = args.duration * len(cases)
    figures = {
        'cases': len(cases),
        'simulated_s_per_case': args.duration,
        'first_call_s': first_call_s,
        'vectorised_p50_s': percentile(vectorised, 50),
        'vectorised_p90_s': percentile(vectorised, 90),
        'stepwise_p50_s': percentile(stepwise, 50),
        'speedup_p50': statistics.median(stepwise) / statistics.median(vectorised),
        'vectorised_simulated_s_per_s': simulated / statistics.median(vectorised),
        'stepwise_simulated_s_per_s': simulated / statistics.median(stepwise),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f'offline sine sweep: {len(cases)} cases x {args.duration:g} s at 1 kHz')
    print(f'  first call (compile or cache load): {first_call_s:.2f} s')
    print(
        f'  vectorised   p50 {figures["vectorised_p50_s"]:.3f} s  p90 {figures["vectorised_p90_s"]:.3f} s'
        f'  ({figures["vectorised_simulated_s_per_s"]:,.0f} simulated s/s)'
    )
    print(
        f'  single-step  p50 {figures["stepwise_p50_s"]:.3f} s'
        f'  ({figures["stepwise_simulated_s_per_s"]:,.0f} simulated s/s)'
    )
    print(f'  speed-up (p50 / p50): {figures["speedup_p50"]:.1f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())

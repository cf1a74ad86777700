"""Benchmark: the most messages per second the bag_recorder records with zero loss.

Starts the real bag_recorder (its own process, as the supervisor starts it), publishes
sensor_msgs/JointState on /joint_states from this process at a rate, in bursts every
millisecond, for --duration seconds, stops the recorder with SIGINT (it takes what is queued
and finishes the bag) and counts the messages in the bag against those published (each
carries its sequence number in its stamp, so a lost message is a missing stamp). Rates double
from --start until a run loses messages or the publisher cannot offer the rate, then the
interval between the last good and the first bad rate is halved --refine times; the answer is
the highest rate recorded completely. The baseline, in the same run, is the same recorder
spun by rclpy's executor, one callback per message (FORCE_CONTROL_SPIN=executor). The graph
itself needs about 5,000 messages/s (wrench, joint state, command, controller state and, in
lockstep, /clock at 1 kHz).

    .venv/bin/python bench/recorder_throughput.py [--duration 5] [--start 2000] [--max 128000] [--no-baseline] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import rclpy
from benchlib import cpu_seconds, private_ros_environment, run_main
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from force_control.protocol import DATA_HISTORY_DEPTH
from force_control.ros.loop import SPIN_ENV
from force_control.ros.wire import JointStateEncoder
from force_control_bags import decode as cdr
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.reader import open_bag

TOPIC = '/joint_states'


def once(node: Node, rate: int, duration_s: float, spin: str, workdir: Path) -> dict[str, Any]:
    """Publish ``rate`` messages/s for ``duration_s`` to a fresh recorder; what reached the bag."""
    name = f'{spin}_{rate}_{time.time_ns()}'
    env = {**os.environ, SPIN_ENV: spin}
    recorder = subprocess.Popen(
        [
            str(Path(sys.executable).parent / 'bag_recorder'),
            '--ros-args',
            '-p',
            f'output_dir:={workdir}',
            '-p',
            f'bag_name:={name}',
            '-p',
            f'topics:={TOPIC}',
            '-p',
            'record_parameters:=false',
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=env,
    )
    publisher = node.create_publisher(
        JointState, TOPIC, QoSProfile(depth=DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    )  # as the stage's
    try:
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline or recorder.poll() is not None:
                msg = f'the recorder never subscribed to {TOPIC}'
                raise RuntimeError(msg)
            time.sleep(0.05)
        time.sleep(0.5)  # the writer's side of the match
        encoder = JointStateEncoder('axis')
        sent = 0
        before = cpu_seconds(recorder.pid)
        began = time.monotonic()
        end = began + duration_s
        while (now := time.monotonic()) < end:
            due = round((now - began) * rate)
            while sent < due:
                publisher.publish(encoder.encode(sent * 1000, 0.0, 0.0, 0.0))
                sent += 1
            time.sleep(0.001)
        elapsed = time.monotonic() - began
        cpu = 100.0 * (cpu_seconds(recorder.pid) - before) / elapsed
    finally:
        recorder.send_signal(signal.SIGINT)
        try:
            recorder.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(recorder.pid, signal.SIGKILL)
            recorder.wait()
        node.destroy_publisher(publisher)
    bag = open_bag(workdir / name)
    buffers = read_topic_buffers(bag, [TOPIC])
    recorded = len(set(cdr.joint_state(buffers[TOPIC])['stamp_ns'].tolist())) if TOPIC in buffers else 0
    return {
        'rate': rate,
        'offered_per_s': sent / elapsed,
        'sent': sent,
        'recorded': recorded,
        'lost': sent - recorded,
        'recorder_cpu_pct': round(cpu, 1),
    }


def search(node: Node, args: argparse.Namespace, spin: str, workdir: Path) -> dict[str, Any]:
    """Double the rate until loss (or the publisher's own limit), then halve the interval
    between the last good and the first bad rate --refine times; the best lossless rate."""
    runs = []

    def good(rate: int) -> bool:
        run = once(node, rate, args.duration, spin, workdir)
        runs.append(run)
        if not args.json:
            print(
                f'  {spin:<9} {rate:>7}/s offered {run["offered_per_s"]:>9.0f}/s, lost {run["lost"]:>6}, '
                f'recorder {run["recorder_cpu_pct"]:.0f} % CPU',
                file=sys.stderr,
            )
        return not run['lost'] and run['offered_per_s'] >= 0.95 * rate

    low, high = 0, args.start
    while high <= args.max and good(high):
        low, high = high, high * 2
    if low and high <= args.max:
        for _ in range(args.refine):
            middle = (low + high) // 2
            low, high = (middle, high) if good(middle) else (low, middle)
    lossless = [r for r in runs if not r['lost'] and r['offered_per_s'] >= 0.95 * r['rate']]
    return {
        'spin': spin,
        'max_lossless_per_s': max((r['offered_per_s'] for r in lossless), default=0.0),
        'limited_by': (
            'loss' if any(r['lost'] for r in runs) else 'publisher' if len(lossless) < len(runs) else '--max'
        ),
        'runs': runs,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--duration', type=float, default=5.0, help='seconds per rate (default 5)')
    parser.add_argument('--start', type=int, default=2000, help='first rate, messages/s (default 2000)')
    parser.add_argument('--max', type=int, default=128_000, help='highest rate tried (default 128000)')
    parser.add_argument('--refine', type=int, default=2, help='bisections after the first loss (default 2)')
    parser.add_argument('--no-baseline', action='store_true', help='skip the plain-executor baseline')
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    args = parser.parse_args()
    private_ros_environment()
    rclpy.init()
    node = Node('recorder_throughput_bench')
    try:
        with tempfile.TemporaryDirectory() as workdir:
            results = [search(node, args, 'hot', Path(workdir))]
            if not args.no_baseline:
                results.append(search(node, args, 'executor', Path(workdir)))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    out: dict[str, Any] = {'duration_s': args.duration, 'results': results}
    if len(results) == 2 and results[1]['max_lossless_per_s']:
        out['ratio_vs_executor'] = results[0]['max_lossless_per_s'] / results[1]['max_lossless_per_s']
    print(json.dumps(out))
    if not args.json:
        for result in results:
            print(
                f'{result["spin"]:<9} {result["max_lossless_per_s"]:>9.0f} messages/s with zero loss '
                f'(limited by {result["limited_by"]})'
            )
        if 'ratio_vs_executor' in out:
            print(f'ratio     {out["ratio_vs_executor"]:.2f}x the executor baseline')
    return 0


if __name__ == '__main__':
    run_main(main)

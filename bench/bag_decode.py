"""Benchmark: decoding a bag's fixed-layout topics vectorised vs rosbags' per-message deserialise.

Writes a synthetic bag of the whole graph at 1 kHz (wrench, joint states, commands, controller
state, clock: five messages per sample, as the recorder writes them), then measures on the
same bag, in the same run:

* vectorised: read the four fixed-layout topics and decode them with force_control_bags.decode;
* rosbags: AnyReader + deserialize per message, the usual way;
* analyse: the whole ``force_bag analyse`` of the bag.

    .venv/bin/python bench/bag_decode.py [--minutes M] [--repeats N] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from force_control.protocol import STATE_TYPE, sample_echo
from force_control_bags import decode as cdr
from force_control_bags.analysis import analyse
from force_control_bags.chunks import read_topic_buffers
from force_control_bags.format import qos_profile
from force_control_bags.reader import open_bag
from force_control_bags.run import STATE_TOPIC
from force_control_bags.writer import BagWriter
from force_control_msgs.msg import ControllerState

TOPICS = {
    '/force_torque_sensor_broadcaster/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/velocity_controller/commands': 'std_msgs/msg/Float64MultiArray',
    STATE_TOPIC: STATE_TYPE,
    '/clock': 'rosgraph_msgs/msg/Clock',
}
FIXED = list(TOPICS)[:4]


def write_bag(directory: Path, samples: int) -> None:
    writer = BagWriter(directory)
    for topic, type_name in TOPICS.items():
        writer.add_topic(topic, type_name, [qos_profile()])
    writer.set_custom_data(
        'parameters/outer_force_controller',
        'controller: ttca\nreference.type: sine\n'
        'reference.frequency_hz: 1.0\nreference.offset_n: 0.3\nreference.amplitude_n: 0.2\n',
    )
    wrench, joints, clock = WrenchStamped(), JointState(), Clock()
    command, state = Float64MultiArray(), ControllerState()
    wrench.header.frame_id = 'ft_sensor'
    joints.name = ['axis']
    state.header.frame_id = 'ft_sensor'
    base = 1_700_000_000_000_000_000
    for n in range(samples):
        stamp = n * 1_000_000
        t = stamp / 1e9
        desired = 0.3 + 0.2 * math.sin(2 * math.pi * t)
        force = desired + 0.002 * math.sin(2 * math.pi * 7 * t)
        for msg in (wrench.header, joints.header, state.header):
            msg.stamp.sec, msg.stamp.nanosec = stamp // 10**9, stamp % 10**9
        clock.clock.sec, clock.clock.nanosec = stamp // 10**9, stamp % 10**9
        wrench.wrench.force.z = force
        joints.position, joints.velocity, joints.effort = [force / 86.9], [0.01], [1.0]
        command.layout.dim = [MultiArrayDimension(label=sample_echo(stamp), size=1, stride=1)]
        command.data = [0.01]
        state.t_s, state.f_d_n, state.f_n, state.df_n = t, desired, force, force - desired
        state.xd_dot_m_per_s = state.command = 0.01
        state.gamma_hat_m_per_n, state.mode, state.flags = 0.0115, 2, 1
        log = base + stamp
        for topic, msg in zip(TOPICS, (wrench, joints, command, state, clock), strict=True):
            writer.write(topic, serialize_message(msg), log, log)
    writer.close()


def vectorised(path: Path) -> int:
    data = read_topic_buffers(open_bag(path), FIXED)
    cdr.wrench_stamped(data[FIXED[0]])
    cdr.joint_state(data[FIXED[1]])
    cdr.float64_multi_array(data[FIXED[2]])
    cdr.controller_state(data[FIXED[3]])
    return sum(len(d) for d in data.values())


def per_message(path: Path) -> int:
    count = 0
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic in FIXED]
        for connection, _, raw in reader.messages(connections=connections):
            reader.deserialize(raw, connection.msgtype)
            count += 1
    return count


def timed(function: object, path: Path, repeats: int) -> tuple[float, int]:
    times, count = [], 0
    for _ in range(repeats):
        started = time.perf_counter()
        count = function(path)  # type: ignore[operator]
        times.append(time.perf_counter() - started)
    return statistics.median(times), count


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--minutes', type=float, default=1.0, help='simulated minutes of 1 kHz data (default 1)')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    samples = round(args.minutes * 60_000)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'bench'
        started = time.perf_counter()
        write_bag(path, samples)
        written_s = time.perf_counter() - started
        fast_s, fast_n = timed(vectorised, path, args.repeats)
        slow_s, slow_n = timed(per_message, path, max(1, args.repeats // 2))
        analyse_s, _ = timed(lambda p: analyse(open_bag(p)), path, args.repeats)
        size = (path / 'bench_0.mcap').stat().st_size
    figures = {
        'samples': samples,
        'bag_mib': size / 2**20,
        'write_s': written_s,
        'vectorised_s': fast_s,
        'vectorised_msgs_per_s': fast_n / fast_s,
        'rosbags_s': slow_s,
        'rosbags_msgs_per_s': slow_n / slow_s,
        'speedup': (fast_n / fast_s) / (slow_n / slow_s),
        'analyse_s': analyse_s,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(
        f'bag: {args.minutes:g} min at 1 kHz, {samples * len(TOPICS):,} messages, {figures["bag_mib"]:.0f} MiB '
        f'(written in {written_s:.1f} s)'
    )
    print(
        f'  vectorised decode  {fast_s:.2f} s  {figures["vectorised_msgs_per_s"]:,.0f} msgs/s (4 fixed-layout topics)'
    )
    print(f'  rosbags per msg    {slow_s:.2f} s  {figures["rosbags_msgs_per_s"]:,.0f} msgs/s (same topics)')
    print(f'  speed-up           {figures["speedup"]:.1f}x')
    print(f'  force_bag analyse  {analyse_s:.2f} s for the whole bag')
    return 0


if __name__ == '__main__':
    sys.exit(main())

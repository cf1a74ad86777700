"""Run a benchmark inside a network namespace of its own that has nothing but lo, under SUBNET.

    .venv/bin/python bench/in_netns.py [--profile FILE] [--capture FILE] -- bench/cli_beside_loop.py ...

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps always adds Fast DDS's
shared-memory transport back (doc/ros2_tools.md), so the nodes cannot leave it; under SUBNET it
applies a profile's transports as written - but SUBNET discovery is multicast, which on a real
host leaves the machine. So this runs the benchmark in a namespace made for it (``ip netns``,
root), whose only interface is lo (multicast on, 224.0.0.0/4 routed to it), with SUBNET
discovery and ``FASTRTPS_DEFAULT_PROFILES_FILE`` set to ``--profile`` (default
bench/fastdds_udp_only.xml: UDPv4 only, no shared memory). A benchmark that starts ``ros2``-like
commands (cli_beside_loop) gives them a stock environment: no profile, so they keep shared memory.

Two packet captures (tcpdump, Debian's ``tcpdump``) run inside the namespace for the whole run,
on every interface: one counts every packet, the other keeps each packet that is not IP between
loopback (127.0.0.0/8) and multicast addresses (the kernel's IGMP joins, from 0.0.0.0, aside;
``--capture`` keeps that file). None, with the
namespace's interfaces still only lo at the end, is the proof that nothing but lo carried the
run. The namespace is deleted on every way out. The benchmark's own output comes first, then one
JSON line of the captures' counts.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import ONLY_LO_ENV, run_main

HERE = Path(__file__).resolve().parent
PROFILE = HERE / 'fastdds_udp_only.xml'
# From loopback or multicast - or 0.0.0.0, the kernel's IGMP reports as it joins a group on lo -
# to loopback or multicast.
LOOPBACK_OR_MULTICAST = (
    '(src net 127.0.0.0/8 or src net 224.0.0.0/4 or src host 0.0.0.0) and (dst net 127.0.0.0/8 or dst net 224.0.0.0/4)'
)


def links(namespace: str) -> list[str]:
    """The names of the namespace's interfaces."""
    listed = subprocess.run(['ip', '-n', namespace, '-o', 'link'], capture_output=True, text=True, check=True)
    return [line.split(':')[1].strip() for line in listed.stdout.splitlines() if line.strip()]


def ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


def tcpdump(namespace: str, *args: str) -> subprocess.Popen[str]:
    """tcpdump on every interface of the namespace (stderr kept: its counts come at exit)."""
    return subprocess.Popen(
        ['ip', 'netns', 'exec', namespace, 'tcpdump', '-i', 'any', '-nn', *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(process: subprocess.Popen[str]) -> dict[str, int]:
    """Stop a tcpdump; its own counts ("N packets captured", "... received by filter", "... dropped by kernel")."""
    process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate()
    counts = {}
    for number, what in re.findall(r'^(\d+) packets? (captured|received by filter|dropped by kernel)', err, re.M):
        counts[what.replace(' ', '_')] = int(number)
    return counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        '--profile', type=Path, default=PROFILE, help=f"the nodes' Fast DDS profile (default {PROFILE.name})"
    )
    parser.add_argument('--capture', type=Path, default=None, help='keep the packet capture in this file')
    parser.add_argument('command', nargs=argparse.REMAINDER, help='-- then the benchmark and its arguments')
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ['--'] else args.command
    if not command:
        parser.error('no benchmark given: -- bench/cli_beside_loop.py ...')
    missing = [tool for tool in ('ip', 'tcpdump') if shutil.which(tool) is None]
    if missing:
        parser.error(f'needs {" and ".join(missing)} (Debian: apt-get install iproute2 tcpdump)')
    if os.geteuid() != 0:
        parser.error('needs root, to make a network namespace')
    if not args.profile.is_file():
        parser.error(f'--profile {args.profile}: no such file')
    namespace = f'fc_lo_{os.getpid()}'
    with tempfile.TemporaryDirectory() as workdir:
        capture = args.capture or Path(workdir) / 'foreign.pcap'
        ip('netns', 'add', namespace)
        captures: list[subprocess.Popen[str]] = []
        try:
            ip('-n', namespace, 'link', 'set', 'dev', 'lo', 'up', 'multicast', 'on')
            ip('-n', namespace, 'route', 'add', '224.0.0.0/4', 'dev', 'lo')
            interfaces = links(namespace)
            assert interfaces == ['lo'], f'the namespace has more than lo: {interfaces}'
            # Every packet counted, none kept (a 1 kHz graph over UDP makes millions); and every
            # packet that is not IP between loopback and multicast addresses kept, to be shown.
            captures.append(tcpdump(namespace, '-s', '64', '-w', '/dev/null'))
            captures.append(tcpdump(namespace, '-U', '-w', str(capture), f'not ({LOOPBACK_OR_MULTICAST})'))
            time.sleep(1.0)  # listening before the first participant
            env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', ONLY_LO_ENV: '1'}
            env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(args.profile.resolve())
            status = subprocess.run(['ip', 'netns', 'exec', namespace, sys.executable, *command], env=env, check=False)
            interfaces = links(namespace)
        finally:
            counts = [finish(c) for c in captures]
            subprocess.run(['ip', 'netns', 'del', namespace], check=False)
    every, foreign = counts
    report = {
        'namespace_interfaces': interfaces,
        'packets': every,
        'foreign_packets': foreign,
        'profile': args.profile.name,
        'benchmark_status': status.returncode,
    }
    print(json.dumps({'capture': report}))
    only_lo = interfaces == ['lo'] and foreign.get('captured', -1) == 0 and every.get('captured', 0) > 0
    print(
        f'capture in the namespace (interfaces: {", ".join(interfaces)}): {every.get("captured")} packets, '
        f'{every.get("dropped_by_kernel")} dropped by the kernel from the count; '
        f'{foreign.get("captured")} with an address outside loopback and multicast, or not IP: '
        + ('nothing but lo' if only_lo else 'NOT only lo')
    )
    return status.returncode or (0 if only_lo else 1)


if __name__ == '__main__':
    run_main(main)

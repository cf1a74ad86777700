"""Benchmark: spurious stale-force stops while `ros2`-like commands run beside the loop.

The README's three-shell workflow with the default configuration: sim_stage in real time,
outer_force_controller (sensor_timeout_ms 20), bag_recorder unless --no-record; and in a
"third shell", one command after another, each a new Python process that makes one call and
exits as a `ros2 param get/set/describe`, `ros2 service call` or `ros2 topic echo --once` does
(src/sim_stage/test/cli_like.py; a real `ros2` command costs about a CPU-second of start-up on two cores,
and so does this). Every latched stale-force stop is counted and reset, as an operator would.

Beside it, in the same run, the machine's own floor for that timeout: how many wake-ups of a
1 ms periodic C thread (cyclictest, Debian's rt-tests, when installed) or else of this
script's own Python sleeper thread came more than sensor_timeout_ms late. Each stop also names
the command under way and the stage's own worst tick delay that second: at or past the timeout,
the stage itself stalled (its publishes blocked), not the samples' way to the controller.

With ``--cli-profile shipped`` the commands run as a user's shell would with
``FASTRTPS_DEFAULT_PROFILES_FILE`` pointing at config/fastdds_udp_data.xml (their user data over
UDP: doc/ros2_tools.md); ``--commands force_param`` runs the project's own ``force_param``
instead of the stand-ins, as it runs (it joins over UDP by itself, force_control.ros.transport).
With ``--stale-resume-ms`` the controller rides through stale stops that short
(``stale_resume_ms``): those are counted apart, with each one's gap from the controller's log,
and only the stops that stay latched are reset and counted as stops.

    .venv/bin/python bench/cli_beside_loop.py [--duration 900] [--no-record] [--pause 0]
        [--cli-profile none|shipped|FILE] [--commands cli|force_param] [--stale-resume-ms 0]
        [--keep DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from benchlib import cpu_seconds, private_ros_environment, run_main
from diagnostic_msgs.msg import DiagnosticArray

from force_control.core.safety import StopReason
from force_control.ros.transport import PROFILE_ENV, shipped_profile
from sim_stage.graph.supervisor import Supervisor

RODE = re.compile(r'stale force rode through: no sample for ([0-9.]+) ms')
REPO = Path(__file__).resolve().parents[1]
CLI_LIKE = REPO / 'src' / 'sim_stage' / 'test' / 'cli_like.py'
CONTROLLER = 'outer_force_controller'
STAGE_LOOP = 'sim_stage: loop'  # the stage's per-second loop report on /diagnostics
TIMEOUT_MS = 20.0  # the controller's default sensor_timeout_ms
STALE = int(StopReason.STALE)  # its safe_stop code on /diagnostics
# What a user types in the third shell, round robin.
COMMANDS = [
    ['param-get', '/outer_force_controller', 'k_f'],
    ['param-set', '/outer_force_controller', 'controller', 'ttc'],
    ['param-describe', '/outer_force_controller', 'k_f'],
    ['param-set', '/outer_force_controller', 'controller', 'ttca'],
    ['topic-echo-once', '/outer_force_controller/state'],
    ['service-call', '/bag_recorder/status'],
]
# The same through the project's own tool.
FORCE_PARAM = Path(sys.prefix) / 'bin' / 'force_param'
FORCE_PARAM_COMMANDS = [
    ['get', '/outer_force_controller', 'k_f'],
    ['set', '/outer_force_controller', 'controller', 'ttc'],
    ['describe', '/outer_force_controller', 'k_f'],
    ['set', '/outer_force_controller', 'controller', 'ttca'],
    ['list', '/sim_stage'],
    ['call', '/bag_recorder/status'],
]


class Sleeper(threading.Thread):
    """A 1 ms periodic Python thread counting its wake-ups later than ``late_ms``."""

    def __init__(self, late_ms: float) -> None:
        super().__init__(daemon=True)
        self.late_ns = round(late_ms * 1e6)
        self.wakeups = 0
        self.late = 0
        self.stop = threading.Event()

    def run(self) -> None:
        deadline = time.monotonic_ns() + 1_000_000
        while not self.stop.is_set():
            time.sleep(max(0, deadline - time.monotonic_ns()) / 1e9)
            now = time.monotonic_ns()
            self.wakeups += 1
            if now - deadline > self.late_ns:
                self.late += 1
            deadline = max(deadline + 1_000_000, now)


def start_floor(duration_s: float) -> tuple[str, Any]:
    """cyclictest for the run's length if installed, else the Python sleeper."""
    cyclictest = shutil.which('cyclictest')
    if cyclictest:
        process = subprocess.Popen(
            [cyclictest, '-q', '-m', '-i', '1000', '-D', f'{round(duration_s)}s', '-h', str(round(TIMEOUT_MS * 1000))],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        return 'cyclictest', process
    sleeper = Sleeper(TIMEOUT_MS)
    sleeper.start()
    return 'python sleeper', sleeper


def stop_floor(kind: str, floor: Any) -> None:
    """End the floor's measurement early, its figures dropped."""
    if kind == 'cyclictest':
        floor.kill()
        floor.wait()
    else:
        floor.stop.set()
        floor.join(timeout=2)


def finish_floor(kind: str, floor: Any) -> dict[str, Any]:
    if kind == 'cyclictest':
        try:
            out, _ = floor.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            floor.terminate()
            out, _ = floor.communicate()
        total = re.search(r'# Total:\s*(\d+)', out)
        over = re.search(r'# Histogram Overflows:\s*(\d+)', out)
        worst = re.search(r'# Max Latencies:\s*(\d+)', out)
        return {
            'floor': kind,
            'wakeups': int(total[1]) if total else 0,
            'late': int(over[1]) if over else 0,
            'max_late_ms': int(worst[1]) / 1000 if worst else float('nan'),
        }
    stop_floor(kind, floor)
    return {'floor': kind, 'wakeups': floor.wakeups, 'late': floor.late}


def run(
    duration_s: float,
    record: bool,
    pause_s: float,
    workdir: Path,
    commands_kind: str,
    cli_profile: Path | None,
    stale_resume_ms: float,
) -> dict[str, Any]:
    stops: list[dict[str, Any]] = []
    commands = failures = 0
    overlay: dict[str, dict[str, Any]] = (
        {'bag_recorder': {'output_dir': str(workdir), 'bag_name': 'cli'}} if record else {}
    )
    if stale_resume_ms:
        overlay[CONTROLLER] = {'stale_resume_ms': stale_resume_ms}
    with Supervisor('realtime', workdir / 'logs', overlay=overlay, record=record) as graph:
        graph.start()
        latest: dict[str, Any] = {}
        stage_delays: deque[float] = deque(maxlen=3)  # the stage's worst tick delay (ms) of its last reports

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == CONTROLLER:
                    latest.update(message=status.message, stop=int(values.get('safe_stop', '0')))
                elif status.name == STAGE_LOOP and 'jitter_max_ms' in values:
                    stage_delays.append(float(values['jitter_max_ms']))

        graph.probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        graph.spin_for(2.0)
        cli_env = dict(graph.env)
        cli_env.pop(PROFILE_ENV, None)
        if cli_profile is not None:
            cli_env[PROFILE_ENV] = str(cli_profile)
        verbs, program = (
            (FORCE_PARAM_COMMANDS, [str(FORCE_PARAM)])
            if commands_kind == 'force_param'
            else (COMMANDS, [sys.executable, str(CLI_LIKE)])
        )
        kind, floor = start_floor(duration_s)
        pids = {started.spec.name: started.process.pid for started in graph.started}
        cpu_before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        cpu_began = time.monotonic()
        caller: subprocess.Popen[bytes] | None = None
        try:
            began = time.monotonic()
            verb: list[str] = []
            called = began
            while time.monotonic() - began < duration_s:
                if caller is None:
                    verb = verbs[commands % len(verbs)]
                    if verb[-1] == '/bag_recorder/status' and not record:
                        verb = verbs[0]
                    called = time.monotonic()
                    caller = subprocess.Popen(
                        [*program, *verb],
                        env=cli_env,
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                    )
                elif caller.poll() is not None:
                    commands += 1
                    failures += caller.returncode != 0
                    caller = None
                    graph.spin_for(pause_s)
                graph.spin_for(0.05)
                if stale_resume_ms and latest.get('stop') == STALE:
                    latest.clear()
                    graph.spin_for(stale_resume_ms / 1000.0 + 1.2)  # a report after the ride-through's window
                    if not latest.get('stop'):
                        continue  # ridden through (the controller's log has it)
                if latest.get('stop'):
                    at = time.monotonic() - began
                    # The command under way then, and how long since it started (its start-up or its call).
                    during = f'{" ".join(verb[:2])}, started {time.monotonic() - called:.1f} s before'
                    graph.spin_for(1.2)  # the stage's report of the second the stop fell in
                    # The stage's own worst tick delay then: past the timeout, the stage itself (its
                    # publishes) stalled; below it, the samples stalled on their way.
                    delay = max(stage_delays, default=math.nan)
                    stops.append(
                        {'at_s': round(at, 1), 'why': latest['message'], 'during': during, 'stage_delay_ms': delay}
                    )
                    print(
                        f"[{at:7.1f} s] {latest['message']} ({during}; the stage's worst tick delay {delay:.1f} ms)",
                        file=sys.stderr,
                        flush=True,
                    )
                    latest.clear()
                    graph.wait_until(lambda: graph.trigger(f'/{CONTROLLER}/reset')[0], 30.0, 'a reset')
                    graph.spin_for(1.5)  # the next report shows the reset
                    latest.clear()
            if caller is not None:
                try:
                    caller.wait(timeout=30)
                except subprocess.TimeoutExpired:  # a command that hangs is a failed one, and is stopped
                    caller.kill()
                    caller.wait()
                commands += 1
                failures += caller.returncode != 0
        except BaseException:  # interrupted (Ctrl-C, SIGTERM): the command under way and the floor go too
            if caller is not None and caller.poll() is None:
                caller.kill()
                caller.wait()
            stop_floor(kind, floor)
            raise
        floor_figures = finish_floor(kind, floor)
        elapsed = time.monotonic() - cpu_began
        cpu = {name: round(100.0 * (cpu_seconds(pid) - cpu_before[name]) / elapsed, 1) for name, pid in pids.items()}
        log = graph.log_dir / f'{CONTROLLER}.log'
        gaps = [float(m) for m in RODE.findall(log.read_text(errors='replace'))] if log.is_file() else []
    stale = [s for s in stops if 'stale' in s['why']]
    return {
        'duration_s': duration_s,
        'record': record,
        'commands': commands_kind,
        'cli_profile': None if cli_profile is None else cli_profile.name,
        'cli_commands': commands,
        'cli_failures': failures,
        'stale_stops': len(stale),
        'stage_stalled': sum(s['stage_delay_ms'] >= TIMEOUT_MS for s in stale),  # of the stale stops
        'other_stops': len(stops) - len(stale),
        'stale_stops_per_15_min': len(stale) * 900.0 / duration_s,
        'node_cpu_pct': cpu,  # of one core, over the run (the commands' own processes not included)
        'stale_resume_ms': stale_resume_ms,
        'ride_throughs': len(gaps),
        'ride_through_gaps_ms': gaps,
        'stops': stops,
        'sensor_timeout_ms': TIMEOUT_MS,
        **floor_figures,
        'floor_late_pct': 100.0 * floor_figures['late'] / max(1, floor_figures['wakeups']),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--duration', type=float, default=900.0, help='seconds (default 900: 15 minutes)')
    parser.add_argument('--no-record', action='store_true', help='without the bag_recorder')
    parser.add_argument(
        '--pause',
        type=float,
        default=0.0,
        help='seconds between one command and the next (default 0: one after another)',
    )
    parser.add_argument(
        '--cli-profile',
        default='none',
        help="the commands' Fast DDS profile: none (as a stock shell), shipped (config/fastdds_udp_data.xml) "
        'or an XML file (default none)',
    )
    parser.add_argument(
        '--commands',
        choices=('cli', 'force_param'),
        default='cli',
        help="the ros2 CLI stand-ins (default) or the project's force_param",
    )
    parser.add_argument(
        '--stale-resume-ms',
        type=float,
        default=0.0,
        help="the controller's stale_resume_ms: stale stops this short ride through (default 0: every one latches)",
    )
    parser.add_argument('--keep', type=Path, default=None, help="keep the run's bag and the nodes' logs in this folder")
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    args = parser.parse_args()
    private_ros_environment()
    profile = {'none': None, 'shipped': shipped_profile()}.get(args.cli_profile, Path(args.cli_profile))
    if args.cli_profile != 'none' and (profile is None or not profile.is_file()):
        parser.error(f'--cli-profile {args.cli_profile}: no such file')
    with tempfile.TemporaryDirectory() as scratch:
        workdir = Path(scratch) if args.keep is None else args.keep
        workdir.mkdir(parents=True, exist_ok=True)
        result = run(
            args.duration, not args.no_record, args.pause, workdir, args.commands, profile, args.stale_resume_ms
        )
    print(json.dumps(result))
    if not args.json:
        print(
            f'{result["cli_commands"]} CLI-like commands in {args.duration:g} s ({result["cli_failures"]} failed); '
            f'stale-force stops: {result["stale_stops"]} ({result["stale_stops_per_15_min"]:.1f} per 15 min), '
            f'other stops: {result["other_stops"]}; in {result["stage_stalled"]} of the stale stops the stage '
            f'itself ticked {TIMEOUT_MS:g} ms or more late'
        )
        if args.stale_resume_ms:
            gaps = result['ride_through_gaps_ms']
            print(
                f'ridden through (stale_resume_ms {args.stale_resume_ms:g}): {len(gaps)} stale stops, '
                f'gaps {", ".join(f"{g:.0f}" for g in gaps) or "-"} ms; the stale stops above stayed latched'
            )
        print("nodes' CPU (% of a core): " + ', '.join(f'{n} {c:.1f}' for n, c in result['node_cpu_pct'].items()))
        print(
            f'floor ({result["floor"]}): {result["late"]} of {result["wakeups"]} wake-ups more than '
            f'{TIMEOUT_MS:g} ms late ({result["floor_late_pct"]:.4f} %)'
        )
        met = result['stale_stops'] == 0 and args.duration >= 900
        print(
            f'goal (15 minutes without a spurious stale-force stop): {"met" if met else "NOT met"}'
            + ('' if args.duration >= 900 else f' (ran {args.duration:g} s, not 900)')
        )
    return 0


if __name__ == '__main__':
    run_main(main)

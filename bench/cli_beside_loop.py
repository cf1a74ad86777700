"""Benchmark: spurious stale-force stops while `ros2`-like commands run beside the loop.

The README's three-shell workflow with the default configuration: sim_stage in real time,
outer_force_controller (sensor_timeout_ms 20), bag_recorder unless --no-record; and in a
"third shell", one command after another, each a new Python process that makes one call and
exits as a `ros2 param get/set/describe`, `ros2 service call` or `ros2 topic echo --once` does
(src/sim_stage/test/cli_like.py; a real `ros2` command costs about a CPU-second of start-up on two cores,
and so does this). Every latched stale-force stop is counted and reset, as an operator would.
``--arm`` runs the simulated arm's graph instead, as `make demo-arm` starts it
(config/arm_graph.yaml: sim_arm at 500 Hz, the controller with config/arm_joint_positions.yaml),
but with the controller's params files as they ship (the demo's own stale_resume_ms aside).

Beside it, in the same run, the machine's own floor for that timeout: how many wake-ups of a
1 ms periodic C thread (cyclictest, Debian's rt-tests, when installed) or else of this
script's own Python sleeper thread came more than sensor_timeout_ms late. Each stop also names
the command under way and the stage's own worst tick delay that second: at or past the timeout,
the stage itself stalled (its publishes blocked), not the samples' way to the controller.

With ``--cli-profile shipped`` the commands run as a user's shell would with
``FASTRTPS_DEFAULT_PROFILES_FILE`` pointing at config/fastdds_udp_data.xml (their user data over
UDP: doc/ros2_tools.md); ``--commands force_param`` runs the project's own ``force_param``
instead of the stand-ins, as it runs (it joins over UDP by itself, force_control.ros.transport).
``--sensor-timeout-ms`` and ``--stale-resume-ms`` set the controller's over its params files
(default: theirs). With a ride-through (``stale_resume_ms`` > 0) the stale stops that short
are counted apart, with each one's gap from the controller's log, and only the stops that stay
latched are reset and counted as stops.

``--suite-load N`` loads the machine as a test suite does, N processes at a time started one
after another (imports, DDS discovery on another domain, disk: bench/machine_load.py), and
``--busy-load N`` adds N busy loops; the load the machine showed over the run (/proc/loadavg,
busy CPU), whoever made it, is in the figures.

    .venv/bin/python bench/cli_beside_loop.py [--duration 900] [--arm] [--no-record] [--pause 0]
        [--cli-profile none|shipped|FILE] [--commands cli|force_param] [--sensor-timeout-ms MS]
        [--stale-resume-ms MS] [--suite-load N] [--busy-load N] [--keep DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchlib import cpu_seconds, private_ros_environment, run_main
from diagnostic_msgs.msg import DiagnosticArray
from machine_load import Floor, LoadMeter, SuiteLoad

from force_control.config import load_controller
from force_control.core.safety import StopReason
from force_control.ros.transport import PROFILE_ENV, shipped_profile
from sim_stage.arm.params import NODE_NAME as ARM
from sim_stage.config_dir import default_config_dir
from sim_stage.graph.spec import CONTROLLER, GRAPH_FILE, STAGE, launch_nodes
from sim_stage.graph.supervisor import Supervisor

# The controller's log: each stale stop as it latched, and with a ride-through how it ended.
LATCHED = re.compile(r'safe stop: stale force[^\n]*?\(last sample ([0-9.]+) ms ago\)')
RODE = re.compile(r'stale force rode through: no sample for ([0-9.]+) ms')
STAYED = re.compile(r'safe stop stays: no sample for ([0-9.]+) ms')
REPO = Path(__file__).resolve().parents[1]
CLI_LIKE = REPO / 'src' / 'sim_stage' / 'test' / 'cli_like.py'
ARM_GRAPH_FILE = 'arm_graph.yaml'  # what `make demo-arm` starts
STALE = int(StopReason.STALE)  # its safe_stop code on /diagnostics
RIDES = 'rides through if samples return'  # in its message while a stale stop may still ride through
# What a user types in the third shell, round robin.
COMMANDS = [
    ['param-get', '/outer_force_controller', 'k_f'],
    ['param-set', '/outer_force_controller', 'controller', 'ttc'],
    ['param-describe', '/outer_force_controller', 'k_f'],
    ['param-set', '/outer_force_controller', 'controller', 'ttca'],
    ['topic-echo-once', '/outer_force_controller/state'],
    ['service-call', '/bag_recorder/status'],
]
# The same through the project's own tool (SIMULATOR: the graph's simulator node).
FORCE_PARAM = Path(sys.prefix) / 'bin' / 'force_param'
SIMULATOR = '/SIMULATOR'
FORCE_PARAM_COMMANDS = [
    ['get', '/outer_force_controller', 'k_f'],
    ['set', '/outer_force_controller', 'controller', 'ttc'],
    ['describe', '/outer_force_controller', 'k_f'],
    ['set', '/outer_force_controller', 'controller', 'ttca'],
    ['list', SIMULATOR],
    ['call', '/bag_recorder/status'],
]


@dataclass(frozen=True)
class Options:
    """One run: what runs, and beside what."""

    duration_s: float
    record: bool = True
    pause_s: float = 0.0
    arm: bool = False
    commands_kind: str = 'cli'
    cli_profile: Path | None = None
    sensor_timeout_ms: float | None = None  # None: the params files'
    stale_resume_ms: float | None = None
    suite_load: int = 0
    busy_load: int = 0

    @property
    def graph_file(self) -> str:
        return ARM_GRAPH_FILE if self.arm else GRAPH_FILE

    @property
    def simulator(self) -> str:
        return ARM if self.arm else STAGE

    def controller_overlay(self) -> dict[str, float]:
        given = {'sensor_timeout_ms': self.sensor_timeout_ms, 'stale_resume_ms': self.stale_resume_ms}
        return {name: value for name, value in given.items() if value is not None}

    def controller_limits_ms(self) -> tuple[float, float]:
        """The controller's sensor_timeout_ms and stale_resume_ms in this run: its params files
        in the graph's order, then this run's own."""
        files = {node.name: node.params_files for node in launch_nodes('realtime', default_config_dir(),
                                                                        graph_file=self.graph_file)}  # fmt: skip
        limits = load_controller(files[CONTROLLER], overrides=self.controller_overlay()).limits
        return limits.sensor_timeout_ns / 1e6, limits.stale_resume_ns / 1e6


def spread(values: list[float]) -> str:
    """min / median / max of ``values`` (ms), as text."""
    if not values:
        return '-'
    return f'{min(values):.1f} / {statistics.median(values):.1f} / {max(values):.1f}'


def rode_through(graph: Supervisor, latest: dict[str, Any], resume_ms: float) -> bool:
    """Whether the stale stop on ``latest`` (the controller's last report, kept up to date while
    the graph spins) rides through: a report without a stop comes before one that says it stays
    (the message no longer says it rides through) or the window and 3 s more have passed."""
    deadline = time.monotonic() + resume_ms / 1000.0 + 3.0
    while time.monotonic() < deadline:
        latest.clear()
        while not latest and time.monotonic() < deadline:
            graph.spin_for(0.05)
        if latest and not latest['stop']:
            return True
        if latest and RIDES not in latest['message']:
            return False
    return False


def run(options: Options, workdir: Path) -> dict[str, Any]:
    timeout_ms, resume_ms = options.controller_limits_ms()
    stops: list[dict[str, Any]] = []
    commands = failures = 0
    overlay: dict[str, dict[str, Any]] = (
        {'bag_recorder': {'output_dir': str(workdir), 'bag_name': 'cli'}} if options.record else {}
    )
    if options.controller_overlay():
        overlay[CONTROLLER] = options.controller_overlay()
    loop_report = f'{options.simulator}: loop'  # the simulator's per-second loop report on /diagnostics
    (workdir / 'load').mkdir(exist_ok=True)
    graph = Supervisor(
        'realtime',
        workdir / 'logs',
        overlay=overlay,
        record=options.record,
        graph_file=options.graph_file,
        simulator=options.simulator,
    )
    load = SuiteLoad(options.suite_load, options.busy_load, (graph.domain_id + 1) % 233, workdir / 'load')
    with graph, load:
        graph.start()
        latest: dict[str, Any] = {}
        # The simulator's worst tick delay (ms) in its reports, with when each came: an overloaded
        # simulator can go without one for minutes, and an old figure says nothing of a new stop.
        stage_delays: deque[tuple[float, float]] = deque(maxlen=3)

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == CONTROLLER:
                    latest.update(message=status.message, stop=int(values.get('safe_stop', '0')))
                elif status.name == loop_report and 'jitter_max_ms' in values:
                    stage_delays.append((time.monotonic(), float(values['jitter_max_ms'])))

        graph.probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        graph.spin_for(2.0)
        cli_env = dict(graph.env)
        cli_env.pop(PROFILE_ENV, None)
        if options.cli_profile is not None:
            cli_env[PROFILE_ENV] = str(options.cli_profile)
        verbs, program = (
            (FORCE_PARAM_COMMANDS, [str(FORCE_PARAM)])
            if options.commands_kind == 'force_param'
            else (COMMANDS, [sys.executable, str(CLI_LIKE)])
        )
        verbs = [[f'/{options.simulator}' if word == SIMULATOR else word for word in verb] for verb in verbs]
        floor = Floor(options.duration_s, timeout_ms)
        meter = LoadMeter()
        meter.start()
        pids = {started.spec.name: started.process.pid for started in graph.started}
        cpu_before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        cpu_began = time.monotonic()
        caller: subprocess.Popen[bytes] | None = None
        try:
            began = time.monotonic()
            verb: list[str] = []
            called = began
            while time.monotonic() - began < options.duration_s:
                if caller is None:
                    verb = verbs[commands % len(verbs)]
                    if verb[-1] == '/bag_recorder/status' and not options.record:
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
                    graph.spin_for(options.pause_s)
                graph.spin_for(0.05)
                if resume_ms and latest.get('stop') == STALE and rode_through(graph, latest, resume_ms):
                    continue  # the controller's log has it
                if latest.get('stop'):
                    at, why = time.monotonic() - began, latest['message']
                    # The command under way then, and how long since it started (its start-up or its call).
                    during = f'{" ".join(verb[:2])}, started {time.monotonic() - called:.1f} s before'
                    graph.spin_for(1.2)  # the stage's report of the second the stop fell in
                    # The stage's own worst tick delay then: past the timeout, the stage itself (its
                    # publishes) stalled; below it, the samples stalled on their way.
                    delay = max((ms for at_s, ms in stage_delays if at_s > time.monotonic() - 3.0), default=math.nan)
                    stops.append({'at_s': round(at, 1), 'why': why, 'during': during, 'stage_delay_ms': delay})
                    print(
                        f"[{at:7.1f} s] {why} ({during}; the stage's worst tick delay {delay:.1f} ms)",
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
            floor.stop()
            meter.finish()
            raise
        floor_figures = floor.finish()
        machine = meter.finish()
        elapsed = time.monotonic() - cpu_began
        cpu = {name: round(100.0 * (cpu_seconds(pid) - cpu_before[name]) / elapsed, 1) for name, pid in pids.items()}
        log = graph.log_dir / f'{CONTROLLER}.log'
        text = log.read_text(errors='replace') if log.is_file() else ''
    stale = [s for s in stops if 'stale' in s['why']]
    hours = options.duration_s / 3600.0
    last_sample_ms = [float(m) for m in LATCHED.findall(text)]  # every stale stop's, ridden through or not
    return {
        'graph': options.graph_file,
        'duration_s': options.duration_s,
        'record': options.record,
        'commands': options.commands_kind,
        'cli_profile': None if options.cli_profile is None else options.cli_profile.name,
        'cli_commands': commands,
        'cli_failures': failures,
        'sensor_timeout_ms': timeout_ms,
        'stale_resume_ms': resume_ms,
        'stale_stops': len(stale),  # latched (and reset by the bench)
        'stale_stops_per_hour': len(stale) / hours,
        'stale_stops_per_15_min': len(stale) / hours / 4.0,
        'stage_stalled': sum(s['stage_delay_ms'] >= timeout_ms for s in stale),  # of the stale stops
        'other_stops': len(stops) - len(stale),
        'stale_events': len(last_sample_ms),  # every stale stop, latched or ridden through
        'stale_events_per_hour': len(last_sample_ms) / hours,
        'last_sample_ms': last_sample_ms,
        'ride_throughs': len(RODE.findall(text)),
        'ride_through_gaps_ms': [float(m) for m in RODE.findall(text)],
        'stayed_gaps_ms': [float(m) for m in STAYED.findall(text)],
        'node_cpu_pct': cpu,  # of one core, over the run (the commands' own processes not included)
        'stops': stops,
        **load.figures(),
        **machine,
        **floor_figures,
        'floor_late_pct': 100.0 * floor_figures['late'] / max(1, floor_figures['wakeups']),
    }


def report(result: dict[str, Any]) -> None:
    """The run's figures in words."""
    timeout, duration = result['sensor_timeout_ms'], result['duration_s']
    print(
        f'{result["graph"]}, sensor_timeout_ms {timeout:g}, stale_resume_ms {result["stale_resume_ms"]:g}: '
        f'{result["cli_commands"]} CLI-like commands in {duration:g} s ({result["cli_failures"]} failed); '
        f'stale-force stops latched: {result["stale_stops"]} ({result["stale_stops_per_hour"]:.0f} per hour), '
        f'other stops: {result["other_stops"]}; in {result["stage_stalled"]} of the stale stops the simulator '
        f'itself ticked {timeout:g} ms or more late'
    )
    print(
        f'every stale stop (latched or ridden through): {result["stale_events"]} '
        f'({result["stale_events_per_hour"]:.0f} per hour), last sample min / median / max '
        f'{spread(result["last_sample_ms"])} ms ago'
    )
    if result['stale_resume_ms']:
        gaps = result['ride_through_gaps_ms']
        print(
            f'ridden through: {len(gaps)}, gaps {spread(gaps)} ms; stayed latched: '
            f'{len(result["stayed_gaps_ms"])}, gaps {spread(result["stayed_gaps_ms"])} ms'
        )
    print("nodes' CPU (% of a core): " + ', '.join(f'{n} {c:.1f}' for n, c in result['node_cpu_pct'].items()))
    print(
        f'load: {result["suite_workers"]} suite-like workers ({result["suite_processes"]} processes, '
        f'{result["suite_failed"]} failed), {result["busy_loops"]} busy loops; the machine: load1 mean '
        f'{result["load1_mean"]:.2f} (max {result["load1_max"]:.2f}), CPU {result["machine_cpu_busy_pct"]:.0f} % '
        f'busy of {result["cpus"]}; /proc/loadavg {result["loadavg_start"]} -> {result["loadavg_end"]}'
    )
    print(
        f'floor ({result["floor"]}): {result["late"]} of {result["wakeups"]} wake-ups more than '
        f'{timeout:g} ms late ({result["floor_late_pct"]:.4f} %)'
    )
    met = result['stale_stops'] == 0 and duration >= 900
    print(
        f'goal (15 minutes without a spurious stale-force stop): {"met" if met else "NOT met"}'
        + ('' if duration >= 900 else f' (ran {duration:g} s, not 900)')
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--duration', type=float, default=900.0, help='seconds (default 900: 15 minutes)')
    parser.add_argument('--arm', action='store_true', help="the simulated arm's graph (`make demo-arm`'s)")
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
        '--sensor-timeout-ms',
        type=float,
        default=None,
        help="the controller's sensor_timeout_ms (default: its params files')",
    )
    parser.add_argument(
        '--stale-resume-ms',
        type=float,
        default=None,
        help="the controller's stale_resume_ms: stale stops this short ride through (0: every one latches; "
        "default: its params files')",
    )
    parser.add_argument(
        '--suite-load', type=int, default=0, help='test-suite-like processes at a time beside the graph (default 0)'
    )
    parser.add_argument('--busy-load', type=int, default=0, help='busy-looping processes beside the graph (default 0)')
    parser.add_argument('--keep', type=Path, default=None, help="keep the run's bag and the nodes' logs in this folder")
    parser.add_argument('--json', action='store_true', help='print only the JSON object')
    args = parser.parse_args()
    for flag, value in (('--suite-load', args.suite_load), ('--busy-load', args.busy_load)):
        if not 0 <= value <= 16:
            parser.error(f'{flag} {value}: expected 0 ... 16')
    private_ros_environment()
    profile = {'none': None, 'shipped': shipped_profile()}.get(args.cli_profile, Path(args.cli_profile))
    if args.cli_profile != 'none' and (profile is None or not profile.is_file()):
        parser.error(f'--cli-profile {args.cli_profile}: no such file')
    options = Options(
        duration_s=args.duration,
        record=not args.no_record,
        pause_s=args.pause,
        arm=args.arm,
        commands_kind=args.commands,
        cli_profile=profile,
        sensor_timeout_ms=args.sensor_timeout_ms,
        stale_resume_ms=args.stale_resume_ms,
        suite_load=args.suite_load,
        busy_load=args.busy_load,
    )
    with tempfile.TemporaryDirectory() as scratch:
        workdir = Path(scratch) if args.keep is None else args.keep
        workdir.mkdir(parents=True, exist_ok=True)
        result = run(options, workdir)
    print(json.dumps(result))
    if not args.json:
        report(result)
    return 0


if __name__ == '__main__':
    run_main(main)

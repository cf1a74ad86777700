"""The node-graph backend of ``force_experiment run``: every case through the real processes.

Each case runs sim_stage in lockstep, outer_force_controller and bag_recorder (started by
sim_stage.graph.supervisor) for exactly ``duration_s`` of simulated time (the stage holds at
``hold_at_s``), into the bag ``OUT/<experiment>/<case>/``; the metrics then come from that bag
alone. A finished case leaves ``case.yaml`` beside its bag, written last, with the parameters it
ran with: a rerun skips the cases that have one for the same parameters and length, and redoes
any other (an interrupted case's bag is complete, but short).
With ``jobs`` > 1 cases run side by side, each graph on a ROS domain of its own; ``composed``
runs each graph as one process (sim_stage.graph.composed).

An interrupt (Ctrl-C, or SIGTERM through sim_stage.graph.processes.stop_on_sigterm) stops the
case in progress at once, wherever it is - starting, running or stopping its graph: with one
job the case runs in the thread the interrupt is raised in; with several, each job's supervisor
is told (``cancelled``) and this thread waits until every job has stopped its graph.
"""

from __future__ import annotations

import os
import shutil
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from force_control.pose_path_params import POSE_PATH_NODE
from force_control_bags.reader import open_bag
from force_control_bags.run import STATE_TOPIC
from sim_stage.experiments.bag_figures import analyse_case
from sim_stage.experiments.spec import CASE_FILE, Case, Experiment, case_dir, case_record, finished
from sim_stage.graph.processes import StalledError, SupervisorError, terminated
from sim_stage.graph.spec import CONTROLLER, RECORDER
from sim_stage.graph.supervisor import Supervisor


@dataclass
class Progress:
    """Shared by the jobs: what is done, for the one-line report on stderr."""

    total: int
    done: int = 0
    simulated_s: float = 0.0
    started: float = 0.0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def line(self, note: str) -> None:
        elapsed = time.monotonic() - self.started
        rate = self.simulated_s / elapsed if elapsed > 0 else 0.0
        end = '\r' if sys.stderr.isatty() else '\n'
        print(
            f'  [{self.done}/{self.total} cases] {note} - {rate:.2f} simulated s per s'.ljust(100),
            end=end,
            file=sys.stderr,
            flush=True,
        )


def run_case(
    experiment: Experiment,
    case: Case,
    out_dir: Path,
    domain_id: int,
    on_samples: Callable[[int], None] | None = None,
    composed: bool = False,
    cancelled: Callable[[], bool] | None = None,
) -> dict[str, Any]:
    """Run one case through the graph and analyse its bag; returns the bag's metrics.
    ``cancelled``: the Supervisor's (stop the case once it says so)."""
    dt_s = experiment.dt_s(case)
    steps = experiment.steps(dt_s)
    directory = case_dir(out_dir, experiment, case)
    if directory.exists():
        shutil.rmtree(directory)  # an interrupted attempt: start the case again
    directory.parent.mkdir(parents=True, exist_ok=True)
    overlay = {
        experiment.simulator: {**case.stage, 'hold_at_s': steps * dt_s},
        CONTROLLER: dict(case.controller),
        RECORDER: {'output_dir': str(directory.parent.resolve()), 'bag_name': case.name},
        **({POSE_PATH_NODE: dict(case.task)} if experiment.task is not None else {}),
    }
    logs = out_dir / experiment.name / '.logs' / case.name
    with Supervisor(
        'lockstep',
        logs,
        params_files=experiment.params_files,
        overlay=overlay,
        domain_id=domain_id,
        config_dir=experiment.config_dir,
        composed=composed,
        graph_file=experiment.graph_file,
        simulator=experiment.simulator,
        cancelled=cancelled,
    ) as graph:
        graph.start()
        # Generous: even a loaded machine runs the lockstep graph at a good fraction of real time.
        graph.wait_for_messages(STATE_TOPIC, steps, timeout_s=120.0 + 20.0 * experiment.duration_s, progress=on_samples)
        codes = graph.stop()
    if any(code not in (0, None) for code in codes):
        msg = f'{case.name}: a node exited with status {codes} (logs in {logs})'
        raise SupervisorError(msg)
    result = analyse_case(open_bag(directory), experiment, case)
    record = {**case_record(experiment, case), 'metrics': result}
    temporary = directory / f'.{CASE_FILE}'
    temporary.write_text(yaml.safe_dump(record, sort_keys=False))
    temporary.replace(directory / CASE_FILE)
    return result


def run_ros(
    experiment: Experiment,
    out_dir: Path,
    jobs: int = 1,
    rerun: bool = False,
    report: Callable[[str], None] | None = None,
    composed: bool = False,
) -> list[Case]:
    """Every unfinished case of ``experiment`` through the graph; returns the cases run."""
    cases = [c for c in experiment.cases() if rerun or not finished(out_dir, experiment, c)]
    skipped = len(experiment.cases()) - len(cases)
    if report and skipped:
        report(f'{skipped} finished case(s) skipped (their bags are in {out_dir / experiment.name})')
    if not cases:
        return []
    progress = Progress(total=len(cases), started=time.monotonic())
    cancel = threading.Event()

    def stopped() -> bool:
        """The jobs' cases stop: cancelled here, or a SIGTERM (its interrupt may be swallowed
        where it lands in this thread, a --jobs 2 run starting: seen to run on for 300 s)."""
        return cancel.is_set() or terminated()

    base = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    free = list(range(jobs))

    def one(case: Case) -> None:
        with progress.lock:
            slot = free.pop()
        last = [0]
        dt_s = experiment.dt_s(case)

        def on_samples(samples: int) -> None:
            with progress.lock:
                progress.simulated_s += (samples - last[0]) * dt_s
                last[0] = samples
                progress.line(f'{case.name}: {samples * dt_s:.1f}/{experiment.duration_s:g} s')

        # jobs > 1: a private domain per job, so that the graphs cannot hear each other
        domain = base if jobs == 1 else (base + 1 + slot) % 233
        try:
            try:
                run_case(experiment, case, out_dir, domain, on_samples, composed, stopped)
            except StalledError as exc:
                # Seen once so far, in a test suite on a loaded machine with --jobs 2: the
                # recorder stopped receiving the stage's per-sample topics (not its diagnostics)
                # while every node ran on. The case is run again once, its first logs kept.
                logs = out_dir / experiment.name / '.logs'
                shutil.rmtree(logs / f'{case.name}.stalled', ignore_errors=True)
                if (logs / case.name).exists():
                    (logs / case.name).rename(logs / f'{case.name}.stalled')
                print(f'\n{case.name}: {exc}; running it again (once)', file=sys.stderr, flush=True)
                with progress.lock:
                    progress.simulated_s -= last[0] * dt_s
                    last[0] = 0
                run_case(experiment, case, out_dir, domain, on_samples, composed, stopped)
        finally:
            with progress.lock:
                free.append(slot)
        with progress.lock:
            progress.done += 1
            progress.line(f'{case.name} done')

    if jobs == 1:  # in this thread, where an interrupt is raised: it stops the case's graph at once
        for case in cases:
            one(case)
        print(file=sys.stderr)
        return cases
    pool = ThreadPoolExecutor(max_workers=jobs)
    futures = [pool.submit(one, case) for case in cases]
    try:
        for future in futures:
            future.result()
    except BaseException:
        cancel.set()
        for future in futures:
            future.cancel()
        # Each job stops its own graph; a second Ctrl-C must not leave this thread before they have.
        while not all(future.done() for future in futures):
            try:
                wait(futures)
            except KeyboardInterrupt:
                continue
        pool.shutdown(wait=True)
        raise
    pool.shutdown(wait=True)
    if terminated():  # the interrupt was swallowed where it landed; the jobs stopped on the flag
        raise KeyboardInterrupt
    print(file=sys.stderr)
    return cases

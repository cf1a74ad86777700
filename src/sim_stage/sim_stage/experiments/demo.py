"""``force_experiment demo``: the node graph in real time, a bag of it, its analysis and plot.

bag_recorder, outer_force_controller (TTCA on the paper's sine test) and sim_stage start as
real processes in real time (sim_stage.graph.supervisor); after ``duration_s`` seconds of
recording they are stopped, and the bag is analysed and plotted as ``force_bag analyse`` would.
With ``arm``, the graph is config/arm_graph.yaml's: sim_arm, the 6-joint arm, in place of the
stage, the controller driving every joint (config/arm_joint_positions.yaml). The controller rides
through stale stops of up to DEMO_STALE_RESUME_MS (``stale_resume_ms``).
Imports rclpy (through the supervisor): the CLI imports this module only for ``demo``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from force_control.cli.common import UsageError
from force_control.core.laws import FLAG_CONTACT
from force_control_bags.analysis import analyse
from force_control_bags.bag_cli import format_analysis, plot_run
from force_control_bags.moving import force_while_moving
from force_control_bags.plots import path_on_surface
from force_control_bags.reader import Bag, open_bag
from force_control_bags.run import STATE_TOPIC
from force_control_bags.series import bag_series
from sim_stage.arm.model import PLATE_HALF_SIZE_M
from sim_stage.arm.params import ARM as ARM_TABLE
from sim_stage.arm.params import NODE_NAME as ARM
from sim_stage.config_dir import default_config_dir
from sim_stage.graph.processes import stop_on_sigterm
from sim_stage.graph.spec import CONTROLLER, DEMO_PARAMS_FILE, GRAPH_FILE, RECORDER, STAGE
from sim_stage.graph.supervisor import Supervisor

POSE_PATH = 'pose_path'

DEMO_STALE_RESUME_MS = 500.0


def demo_controller_overlay() -> dict[str, object]:
    """What the demo sets on the controller over its params files."""
    return {'controller': 'ttca', 'stale_resume_ms': DEMO_STALE_RESUME_MS}


# `--path`: what pose_path streams (its parameters), and the controller's constant f_d.
PATHS = ('line', 'circle', 'raster')
POLISH_PATH = {'path.speed_m_per_s': 0.02, 'path.length_m': 0.06, 'path.radius_m': 0.03, 'path.cycles': 0}
POLISH_FORCE_N = 10.0


def run_demo(duration_s: float, out: Path, name: str = '', arm: bool = False, path: str = '') -> None:
    """Record ``duration_s`` seconds (1 ... 3600) of the graph (``arm``: the simulated arm's)
    into ``out/name`` (default demo_<date>-<time>, or demo_arm_...). ``path`` (with ``arm``):
    pose_path streams that path on the plate (one of PATHS) and the controller holds a
    constant 10 N while the tool follows it (config/arm_polish_graph.yaml)."""
    if not (math.isfinite(duration_s) and 1 <= duration_s <= 3600):
        msg = f'--duration {duration_s!r}: expected seconds in [1, 3600]'
        raise UsageError(msg)
    if path and (not arm or path not in PATHS):
        msg = f'--path {path!r}: expected one of {", ".join(PATHS)}, with --arm'
        raise UsageError(msg)
    kind = f'demo_polish_{path}' if path else 'demo_arm' if arm else 'demo'
    name = name or datetime.now().strftime(f'{kind}_%Y_%m_%d-%H_%M_%S')
    bag_dir = out / name
    if bag_dir.exists():
        msg = f'{bag_dir} exists already: pick another --name'
        raise UsageError(msg)
    config = default_config_dir()
    # A graph's participants are new to each other as it starts, and Fast DDS can then hold a
    # process's publishes for 333 ms (doc/ros2_tools.md): the demo rides through such a stop.
    overlay: dict[str, dict[str, object]] = {
        RECORDER: {'output_dir': str(out.resolve()), 'bag_name': name},
        CONTROLLER: demo_controller_overlay(),
    }
    what = (
        'sim_arm (6 joints, joint_positions; TTCA, f_d = 10 + 5 sin(2 pi 0.5 t) N)'
        if arm
        else 'outer_force_controller (TTCA, sine test) and sim_stage'
    )
    if path:
        overlay[CONTROLLER] = {**demo_controller_overlay(), 'reference.amplitude_n': 0.0}
        # Where the streamed frame (tool0) may go: over the plate (a table, 400 x 400 mm about its
        # point), from the surface up the tool's length and more.
        (x, y, z), (hx, hy, _) = ARM_TABLE.defaults().model.plate_position_m, PLATE_HALF_SIZE_M
        workspace = [x - hx, y - hy, z, x + hx, y + hy, z + 0.3]
        overlay[POSE_PATH] = {'path.shape': path, **POLISH_PATH, 'path.workspace_m': workspace}
        what = (
            f'pose_path (a {path} at {POLISH_PATH["path.speed_m_per_s"] * 1e3:g} mm/s on the plate) and sim_arm '
            f'(6 joints, joint_positions; TTCA, f_d = {POLISH_FORCE_N:g} N)'
        )
    print(f'Starting bag_recorder, {"outer_force_controller and " if arm else ""}{what} in real time '
          f'(logs in {out / ".logs" / name}):')  # fmt: skip
    params_files = [] if arm else [config / DEMO_PARAMS_FILE]
    graph_file, simulator = ('arm_graph.yaml', ARM) if arm else (GRAPH_FILE, STAGE)
    if path:
        graph_file = 'arm_polish_graph.yaml'
    with (
        stop_on_sigterm(),
        Supervisor(
            'realtime',
            out / '.logs' / name,
            params_files=params_files,
            overlay=overlay,
            graph_file=graph_file,
            simulator=simulator,
        ) as graph,
    ):
        graph.start(progress=lambda line: print(f'  {line}', flush=True))
        began = time.monotonic()
        while (elapsed := time.monotonic() - began) < duration_s:
            graph.check_alive()
            graph.spin_for(min(1.0, duration_s - elapsed))
            written = graph.probe.recorded(STATE_TOPIC)
            print(
                f'  {time.monotonic() - began:4.0f}/{duration_s:g} s: {written} controller cycles recorded',
                flush=True,
            )
        codes = graph.stop()
    if any(code not in (0, None) for code in codes):
        msg = f'a node exited with status {codes} (logs in {out / ".logs" / name})'
        raise UsageError(msg)
    bag = open_bag(bag_dir)
    print()
    print(format_analysis(analyse(bag)))
    plot = out / f'{name}.png'
    plot_run(bag, plot)
    if path:
        pictures = out / f'{name}_path.png'
        print(polish_summary(bag, pictures, path))
        print(f"""
bag:  {bag_dir}
plots: {plot}, {pictures}

Run the nodes yourself (three shells; doc/real_arms.md "Force while the tool moves"):
  .venv/bin/sim_arm --ros-args -p servo_interface:=joint_positions
  .venv/bin/outer_force_controller --ros-args --params-file config/outer_force_controller.yaml \\
      --params-file config/arm_joint_positions.yaml -p reference.amplitude_n:=0.0
  .venv/bin/pose_path --ros-args -p path.shape:={path}""")
        return
    if arm:
        print(f"""
bag:  {bag_dir}
plot: {plot}

Look at it:   .venv/bin/force_bag info {bag_dir}
              .venv/bin/force_bag analyse {bag_dir} --plot arm.png
Run the nodes yourself (two shells; doc/real_arms.md "Every joint of an arm"):
  .venv/bin/sim_arm --ros-args -p servo_interface:=joint_positions
  .venv/bin/outer_force_controller --ros-args --params-file config/outer_force_controller.yaml \\
      --params-file config/arm_joint_positions.yaml""")
        return
    print(f"""
bag:  {bag_dir}
plot: {plot}

Look at it:   .venv/bin/force_bag info {bag_dir}
              .venv/bin/force_bag analyse {bag_dir} --plot fig6.png
Run the nodes yourself (three shells; see README "Running the nodes"):
  .venv/bin/sim_stage --ros-args --params-file config/jhu_stage.yaml --params-file config/sine_test.yaml
  .venv/bin/outer_force_controller --ros-args --params-file config/jhu_stage.yaml --params-file config/sine_test.yaml
  .venv/bin/force_param set /outer_force_controller controller ttc
On a full ROS 2 install: ros2 launch sim_stage force_graph.launch.py""")


@dataclass(frozen=True)
class Moving:
    """A moving run's figures from its bag, from when the tool began to move along the path."""

    columns: dict[str, np.ndarray]  # the bag's series, the samples with ground truth only
    began: int  # the first sample the tool had moved 1 mm from where it landed
    travel_m: float  # along the path, in the plane
    seconds: float
    rms_n: float
    peak_n: float
    desired_n: float  # f_d's mean magnitude while moving: the scale of the figures in %
    contact_losses: int  # the true contact opening (the plate's normal force to 0)


def moving_figures(bag: Bag) -> Moving | str:
    """The figures of a moving run (``force_experiment demo --arm --path``), or why there are none."""
    return moving_columns(bag_series(bag))


def moving_columns(every: dict[str, np.ndarray]) -> Moving | str:
    """:func:`moving_figures` of a run's series (``force_bag export``'s columns, a bag's or the
    offline twin's)."""
    # A sample whose ground truth did not arrive (best effort) has NaN there: the others tell it.
    known = np.isfinite(every['truth_tip_x_m'])
    columns = {name: values[known] for name, values in every.items()}
    x, y = columns['truth_tip_x_m'], columns['truth_tip_y_m']
    in_contact = (columns['flags'].astype(int) & FLAG_CONTACT) > 0
    if not in_contact.any():
        return 'the controller never made contact, so the path never began: see the logs'
    landed = int(np.argmax(in_contact))
    # The path begins once the contact has settled, from the tool's place then (pose_path's settle_s).
    moved = np.hypot(x - x[landed], y - y[landed]) > 1e-3
    moved[:landed] = False
    if not moved.any():
        return 'the tool never moved along the path: see the logs (did pose_path start?)'
    began = int(np.argmax(moved))
    rms, peak, lost = force_while_moving(columns['df_n'][began:], columns['truth_normal_force_n'][began:])
    return Moving(
        columns,
        began,
        float(np.sum(np.hypot(np.diff(x[began:]), np.diff(y[began:])))),
        float(columns['t_s'][-1] - columns['t_s'][began]),
        rms,
        peak,
        float(np.mean(np.abs(columns['f_d_n'][began:]))),
        lost,
    )


def moving_pictures(run: Moving, pictures: Path, title: str) -> Path:
    """A moving run's two pictures: its path coloured by force error, and force in time."""
    c, began = run.columns, run.began
    return path_on_surface(
        c['truth_tip_x_m'][began:], c['truth_tip_y_m'][began:], c['df_n'][began:], c['t_s'], c['f_n'], c['f_d_n'],
        pictures, title,
    )  # fmt: skip


def polish_summary(bag: Bag, pictures: Path, shape: str) -> str:
    """What a moving run did, from its bag: the force while the tool moved, the path it went,
    the contact kept; and its two pictures (the path coloured by force error, force in time)."""
    run = moving_figures(bag)
    if isinstance(run, str):
        return run
    speed = POLISH_PATH['path.speed_m_per_s'] * 1e3
    moving_pictures(run, pictures, f'a {shape} at {speed:g} mm/s pressing {run.desired_n:g} N')
    return (
        f'While the tool moved ({run.travel_m * 1e3:.0f} mm along the {shape}, {run.seconds:.1f} s): force error '
        f'{run.rms_n:.3f} N RMS ({100 * run.rms_n / run.desired_n:.2f} % of f_d), {run.peak_n:.3f} N at most '
        f'({100 * run.peak_n / run.desired_n:.2f} %); contact lost {run.contact_losses} time(s)'
    )

"""The pure core imports and runs with rclpy and every ROS message package absent."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap

from test_static_checks import modules

from conftest import REPO

# Written out, so that a module which starts importing ROS fails here instead of leaving the list.
PURE_MODULES = [
    'force_control_bags.analysis',
    'force_control_bags.chunks',
    'force_control_bags.decode',
    'force_control_bags.format',
    'force_control_bags.moving',
    'force_control_bags.msgdefs',
    'force_control_bags.plots',
    'force_control_bags.reader',
    'force_control_bags.recorder_status',
    'force_control_bags.recording',
    'force_control_bags.repair',
    'force_control_bags.run',
    'force_control_bags.topics',
    'force_control_bags.writer',
    'force_control_bags.mcap_writer',
    'force_control_bags.series',
    'force_control.cli.common',
    'force_control.config',
    'force_control.core.chain',
    'force_control.core.command',
    'force_control.core.joint_command',
    'force_control.core.controller',
    'force_control.core.jit',
    'force_control.core.laws',
    'force_control.core.metrics',
    'force_control.core.motion',
    'force_control.core.normal',
    'force_control.core.outputs',
    'force_control.core.paths',
    'force_control.core.reference',
    'force_control.core.safety',
    'force_control.core.servo',
    'force_control.core.stop_latch',
    'force_control.core.timebase',
    'force_control.core.topic_reference',
    'force_control.core.vector',
    'force_control.errors',
    'force_control.layouts',
    'force_control.params',
    'force_control.paramspec',
    'force_control.pose_path_params',
    'force_control.protocol',
    'force_control_bags.recorder_params',
    'force_control_bags.ros.message_types',
    'force_control.ros.exiting',
    'force_control.ros.network',
    'force_control.ros.transport',
    'force_control.ros.params_files',
    'force_control.ros.scheduling',
    'force_control.ros.usage',
    'force_control.ros.wire',
    'force_control.ros.wire_read',
    'force_control.ros.stream_read',
    'sim_stage.arm.arm',
    'sim_stage.arm.command_input',
    'sim_stage.arm.description',
    'sim_stage.arm.model',
    'sim_stage.arm.offline',
    'sim_stage.arm.params',
    'sim_stage.calibration',
    'sim_stage.config_dir',
    'sim_stage.command_gate',
    'sim_stage.errors',
    'sim_stage.experiments.bag_figures',
    'sim_stage.experiments.claims',
    'sim_stage.experiments.overrides',
    'sim_stage.experiments.offline_backend',
    'sim_stage.experiments.report',
    'sim_stage.experiments.spec',
    'sim_stage.experiments.sweep',
    'sim_stage.experiments.tables',
    'sim_stage.graph.pacing',
    'sim_stage.graph.processes',
    'sim_stage.graph.spec',
    'sim_stage.models.plant',
    'sim_stage.models.plant_params',
    'sim_stage.models.sensor',
    'sim_stage.models.stage',
    'sim_stage.models.ticks',
    'sim_stage.offline',
    'sim_stage.params',
    'sim_stage.scenario',
    'sim_stage.servo_input',
    'sim_stage.stage_config',
    'sim_stage.stepwise',
]
BLOCKED = [
    'rclpy',
    'std_msgs',
    'geometry_msgs',
    'sensor_msgs',
    'diagnostic_msgs',
    'rosgraph_msgs',
    'builtin_interfaces',
    'rcl_interfaces',
    'std_srvs',
    'force_control_msgs',
]


def test_pure_modules_import_and_simulate_without_rclpy() -> None:
    code = textwrap.dedent(f"""
        import sys
        for name in {BLOCKED!r}:
            sys.modules[name] = None  # any import of it now raises ImportError
        import importlib
        for module in {PURE_MODULES!r}:
            importlib.import_module(module)
        from force_control.config import DEFAULTS
        from sim_stage.offline import simulate
        from sim_stage.scenario import Scenario
        from sim_stage.stage_config import STAGE
        stage = STAGE.build({{}})
        tr = simulate([Scenario(DEFAULTS.law, DEFAULTS.reference, stage.plant, stage.sensor, duration_s=0.5)])
        assert tr.force_n.shape == (1, 500)
        leaked = sorted(m for m in sys.modules if m.split('.')[0] in {BLOCKED!r} and sys.modules[m] is not None)
        assert not leaked, leaked
        print('ok')
    """)
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ok'


def test_the_simulators_rows_need_nothing_of_the_experiment_harness() -> None:
    """sim_stage's and sim_arm's parameter tables load no module of the graph's or the
    experiments' tools (sim_stage.graph, sim_stage.experiments)."""
    code = textwrap.dedent("""
        import sys
        import sim_stage.arm.params, sim_stage.params, sim_stage.stage_config
        print(sorted(m for m in sys.modules if m.startswith(('sim_stage.graph', 'sim_stage.experiments'))))
    """)
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'


def test_the_list_of_pure_modules_is_every_module_without_ros_imports() -> None:
    """A new pure module joins the list; one that gains a ROS import fails the test above first."""
    assert sorted(PURE_MODULES) == modules(ros=False)


def test_the_design_tables_pure_label_is_only_on_pure_modules() -> None:
    """doc/design.md's "Who owns what": a row ending "(pure)" names only modules of the list."""
    package = ''
    labelled: list[str] = []
    for line in (REPO / 'doc' / 'design.md').read_text(encoding='utf-8').splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if not line.startswith('| ') or len(cells) < 3 or cells[0] == 'package':
            continue
        package = cells[0] or package
        if cells[2].endswith('(pure)'):
            labelled += [f'{package}.{m.replace("/", ".")}' for m in re.findall(r'`([\w/]+)`', cells[1])]
    assert len(labelled) > 30, 'the table was not found'
    assert not sorted(set(labelled) - set(PURE_MODULES))

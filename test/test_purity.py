"""The pure core imports and runs with rclpy and every ROS message package absent."""

from __future__ import annotations

import subprocess
import sys
import textwrap

PURE_MODULES = [
    'sim_stage.errors', 'sim_stage.jit', 'sim_stage.paramspec', 'sim_stage.params',
    'sim_stage.plant', 'sim_stage.sensor', 'sim_stage.protocol', 'sim_stage.stage',
    'force_control.errors', 'force_control.laws', 'force_control.reference',
    'force_control.analysis', 'force_control.offline', 'force_control.params',
    'force_control.paper', 'force_control.calibration', 'force_control.cli_experiment',
]
BLOCKED = ['rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
           'builtin_interfaces', 'rcl_interfaces', 'std_srvs']


def test_pure_modules_import_and_simulate_without_rclpy() -> None:
    code = textwrap.dedent(f"""
        import sys
        for name in {BLOCKED!r}:
            sys.modules[name] = None  # any import of it now raises ImportError
        import importlib
        for module in {PURE_MODULES!r}:
            importlib.import_module(module)
        from force_control.laws import LawParams
        from force_control.offline import Scenario, simulate
        from force_control.reference import ReferenceParams
        tr = simulate([Scenario(law=LawParams(), reference=ReferenceParams(), duration_s=0.5)])
        assert tr.force_n.shape == (1, 500)
        leaked = sorted(m for m in sys.modules if m.split('.')[0] in {BLOCKED!r} and sys.modules[m] is not None)
        assert not leaked, leaked
        print('ok')
    """)
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ok'

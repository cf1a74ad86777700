"""The pure core imports and runs with rclpy and every ROS message package absent."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from test_static_checks import modules

PURE_MODULES = modules(ros=False)  # every module that uses no rclpy, directly or not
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
    assert len(PURE_MODULES) >= 20
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ok'

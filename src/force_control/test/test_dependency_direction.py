"""force_control is the product and runs without the simulator: nothing in it imports sim_stage.
sim_stage is the bench and depends on force_control."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

FORCE_CONTROL = Path(__file__).resolve().parents[1]
IMPORT_OF_SIM_STAGE = re.compile(r'^\s*(?:import sim_stage\b|from sim_stage\b)', re.M)


def force_control_modules() -> list[str]:
    package = FORCE_CONTROL / 'force_control'
    return sorted(
        '.'.join(('force_control', *path.relative_to(package).with_suffix('').parts)).removesuffix('.__init__')
        for path in package.rglob('*.py')
    )


def test_no_force_control_source_imports_sim_stage() -> None:
    sources = [*FORCE_CONTROL.rglob('*.py')]
    assert len(sources) >= 25
    offenders = [
        str(p.relative_to(FORCE_CONTROL)) for p in sources if IMPORT_OF_SIM_STAGE.search(p.read_text(encoding='utf-8'))
    ]
    assert not offenders, offenders


def test_every_force_control_module_imports_with_sim_stage_absent() -> None:
    modules = force_control_modules()
    assert len(modules) >= 25 and 'force_control.nodes.controller_node' in modules
    code = textwrap.dedent(f"""
        import importlib, sys
        sys.modules['sim_stage'] = None  # any import of it now raises ImportError
        for module in {modules!r}:
            importlib.import_module(module)
        assert not [m for m in sys.modules if m.startswith('sim_stage.')]
        print('ok')
    """)
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ok'


def test_the_package_file_does_not_depend_on_the_bench() -> None:
    product = (FORCE_CONTROL / 'package.xml').read_text(encoding='utf-8')
    assert 'sim_stage' not in product

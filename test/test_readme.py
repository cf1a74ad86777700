"""The README's promises: the parameter tables match the specs, CI runs the README's test command.

Run this file directly to rewrite the README's parameter tables from the specs:
    .venv/bin/python test/test_readme.py
"""

from __future__ import annotations

import re

from conftest import REPO
from force_control.params import CONTROLLER_PARAMS
from sim_stage.params import STAGE_PARAMS
from sim_stage.paramspec import markdown_table

README = REPO / 'README.md'
TABLES = {'outer_force_controller': CONTROLLER_PARAMS, 'sim_stage': STAGE_PARAMS}


def render(text: str) -> str:
    for node, table in TABLES.items():
        pattern = re.compile(rf'(<!-- params:{node} -->\n).*?(<!-- /params -->)', re.S)
        rendered = markdown_table(table)
        text, count = pattern.subn(lambda m, body=rendered: m.group(1) + body + '\n' + m.group(2), text)
        assert count == 1, f'README has no params section for {node}'
    return text


def test_readme_parameter_tables_match_the_specs() -> None:
    text = README.read_text(encoding='utf-8')
    assert render(text) == text, 'README parameter tables are stale: run .venv/bin/python test/test_readme.py'


def quick_start_commands() -> list[str]:
    block = README.read_text(encoding='utf-8').split('## Quick start', 1)[1].split('```', 2)[1]
    return [line.split('#')[0].strip() for line in block.splitlines()[1:] if line.strip()]


def test_ci_runs_exactly_the_readme_test_command() -> None:
    commands = quick_start_commands()
    assert commands == ['make demo', 'make test']
    ci = [line.strip() for line in (REPO / '.ci' / 'run').read_text(encoding='utf-8').splitlines()
          if line.strip() and not line.startswith('#') and not line.startswith(('set ', 'cd '))]
    assert ci == ['make test']


def test_make_targets_bootstrap_the_venv_from_the_pinned_requirements() -> None:
    makefile = (REPO / 'Makefile').read_text(encoding='utf-8')
    assert re.search(r'^demo: \$\(STAMP\)', makefile, re.M)
    assert re.search(r'^test: \$\(STAMP\)', makefile, re.M)
    assert '-r requirements.txt' in makefile
    for line in (REPO / 'requirements.txt').read_text(encoding='utf-8').splitlines():
        if line.strip() and not line.startswith('#'):
            assert re.fullmatch(r'[A-Za-z0-9_.\-]+==[0-9][A-Za-z0-9.]*', line.strip()), f'unpinned: {line}'


if __name__ == '__main__':
    README.write_text(render(README.read_text(encoding='utf-8')), encoding='utf-8')
    print(f'updated {README}')

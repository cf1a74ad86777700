"""The README's and the manual's promises: the parameter tables in doc/parameters.md match the
specs, CI runs the README's test command, the README stays short and every link resolves.

Run this file directly to rewrite the parameter tables from the specs:
    PYTHONPATH=. .venv/bin/python test/test_readme.py
"""

from __future__ import annotations

import re

from conftest import REPO, GeneratedDoc, generated_section
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import markdown_table
from sim_stage.arm.params import ARM_PARAMS
from sim_stage.params import STAGE_PARAMS

README = REPO / 'README.md'
PARAMETERS = REPO / 'doc' / 'parameters.md'
TABLES = {'outer_force_controller': CONTROLLER_PARAMS, 'sim_stage': STAGE_PARAMS, 'sim_arm': ARM_PARAMS}


def render(text: str) -> str:
    for node, table in TABLES.items():
        text = generated_section(text, f'params:{node}', '/params', markdown_table(table), 'doc/parameters.md')
    return text


DOC = GeneratedDoc(PARAMETERS, render, 'test/test_readme.py')


def test_the_parameter_tables_match_the_specs() -> None:
    DOC.check()


def quick_start_commands() -> list[str]:
    block = README.read_text(encoding='utf-8').split('## Quick start', 1)[1].split('```', 2)[1]
    return [line.split('#')[0].strip() for line in block.splitlines()[1:] if line.strip()]


def test_the_documented_count_of_bad_parameter_values_is_the_tests_own() -> None:
    from test_bad_parameters import CASES

    text = (REPO / 'doc' / 'testing.md').read_text(encoding='utf-8')
    found = re.search(r'every parameter of every node refused \((\d+)\s+cases', text)
    assert found is not None, 'doc/testing.md no longer counts the bad parameter values'
    assert int(found[1]) == len(CASES), f'doc/testing.md says {found[1]} cases; the test has {len(CASES)}'


def test_ci_runs_exactly_the_readme_test_command() -> None:
    commands = quick_start_commands()
    assert commands == ['make demo', 'make test']
    ci = [
        line.strip()
        for line in (REPO / '.ci' / 'run').read_text(encoding='utf-8').splitlines()
        if line.strip() and not line.startswith('#') and not line.startswith(('set ', 'cd '))
    ]
    assert ci == ['make test']


def test_make_targets_bootstrap_the_venv_from_the_pinned_requirements() -> None:
    makefile = (REPO / 'Makefile').read_text(encoding='utf-8')
    # demo and test need the venv with the interface package built into it, which needs the venv.
    assert re.search(r'^demo: \$\(MSGS\)', makefile, re.M)
    assert re.search(r'^test: \$\(MSGS\)', makefile, re.M)
    assert re.search(r'^\$\(MSGS\): \$\(STAMP\)', makefile, re.M)
    assert '-r requirements.txt' in makefile
    for line in (REPO / 'requirements.txt').read_text(encoding='utf-8').splitlines():
        if line.strip() and not line.startswith('#'):
            assert re.fullmatch(r'[A-Za-z0-9_.\-]+==[0-9][A-Za-z0-9.]*', line.strip()), f'unpinned: {line}'


def test_the_readme_is_read_in_five_minutes_and_the_manual_is_in_doc() -> None:
    lines = README.read_text(encoding='utf-8').splitlines()
    assert len(lines) <= 200, f'README.md has {len(lines)} lines'
    for page in (
        'design',
        'running',
        'real_arms',
        'ros2_tools',
        'parameters',
        'bags',
        'experiments',
        'performance',
        'reliability',
        'testing',
    ):
        assert (REPO / 'doc' / f'{page}.md').is_file(), page


def test_every_relative_link_of_the_readme_and_the_manual_resolves() -> None:
    for page in [README, *sorted((REPO / 'doc').glob('*.md'))]:
        for target in re.findall(r'\]\(([^)#:]+)(?:#[^)]*)?\)', page.read_text(encoding='utf-8')):
            assert (page.parent / target).exists(), f'{page.relative_to(REPO)}: {target}'


if __name__ == '__main__':
    DOC.write()

"""config/jhu_stage.yaml still means what its comments say: re-derive every calibrated figure,
and doc/design.md shows what `force_experiment calibrate` prints. Run this file directly to
rewrite that table:
    PYTHONPATH=.:src/sim_stage/test .venv/bin/python src/sim_stage/test/test_calibration.py
"""

from __future__ import annotations

import pytest

from conftest import CONFIG, REPO, GeneratedDoc, generated_section
from sim_stage.calibration import calibration_figures, derived_mass_kg
from sim_stage.experiments.tables import format_calibration
from sim_stage.stage_config import load_stage


def test_mass_is_the_one_the_2_hz_velocity_error_implies() -> None:
    stage = load_stage([CONFIG / 'jhu_stage.yaml'])
    assert stage.plant.mass_kg == pytest.approx(derived_mass_kg(30000.0, 2.0, 0.17), rel=0.01)
    assert stage.plant.k_v_ns_per_m == 30000.0
    assert stage.plant.stiffness_n_per_m == 86.9
    assert stage.dt_s == 1e-3


def test_every_figure_the_calibration_was_set_from_is_still_reproduced() -> None:
    figures = calibration_figures(load_stage([CONFIG / 'jhu_stage.yaml']))
    lost = [f'{f.name}: model {f.model:.4g} {f.unit}, paper {f.paper}' for f in figures if f.fit and not f.holds]
    assert not lost
    fits = {f.name for f in figures if f.fit}
    assert {'mass derived from the 2 Hz velocity error', 'servo velocity error at 2 Hz'} <= fits
    # The independent checks are the model's results, reported as they come (doc/experiments.md).
    assert 'servo velocity error at 0.5 Hz' in {f.name for f in figures if not f.fit and f.holds is not None}


def test_a_miscalibrated_stage_is_caught() -> None:
    heavy = load_stage([CONFIG / 'jhu_stage.yaml'], overrides={'mass_kg': 800.0})
    failing = {f.name for f in calibration_figures(heavy) if f.holds is False}
    assert 'servo velocity error at 2 Hz' in failing
    assert 'mass derived from the 2 Hz velocity error' in failing


def test_the_defaults_of_the_stage_table_are_the_calibrated_stage() -> None:
    assert load_stage() == load_stage([CONFIG / 'jhu_stage.yaml'])


DESIGN = REPO / 'doc' / 'design.md'


def render(text: str) -> str:
    table = format_calibration(calibration_figures(load_stage([CONFIG / 'jhu_stage.yaml'])))
    return generated_section(text, 'calibrate', '/calibrate', f'```\n{table}\n```', 'doc/design.md')


DOC = GeneratedDoc(DESIGN, render, 'src/sim_stage/test/test_calibration.py')


def test_the_documented_calibration_table_is_what_calibrate_prints() -> None:
    DOC.check()


if __name__ == '__main__':
    DOC.write()

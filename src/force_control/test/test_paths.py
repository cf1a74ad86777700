"""The task's paths without ROS: each shape in the surface's plane, continuous, at its speed, and
back at its start when a cycle ends."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from force_control.core.chain import Chain
from force_control.core.paths import (
    SHAPES,
    PathParams,
    cycle_length_m,
    duration_s,
    path_at,
    path_problem,
    plane_axes,
)
from force_control.errors import ParamsError
from force_control.pose_path_params import POSE_PATH

BASE = replace(POSE_PATH.defaults().path, accel_m_per_s2=0.0)  # steps: the ramp's test is its own
P0 = np.array([-0.49, -0.13, 0.37])
NORMAL = np.array([0.0, 0.0, 1.0])


def trace(params: PathParams, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Done flags, positions and velocities every ``dt`` to 0.2 s past the end."""
    u, w = plane_axes(NORMAL, params.direction)
    t_end = duration_s(params)
    points = [path_at(params, t, P0, u, w) for t in np.arange(0.0, t_end + 0.2, dt)]
    return np.array([d for _, _, d in points]), np.array([p for p, _, _ in points]), np.array([v for _, v, _ in points])


@pytest.mark.parametrize(
    'params',
    [
        replace(BASE, shape='line', length_m=0.06),
        replace(BASE, shape='circle', radius_m=0.03),
        replace(BASE, shape='raster', length_m=0.05, width_m=0.02, spacing_m=0.01),
        replace(BASE, shape='raster', length_m=0.05, width_m=0.01, spacing_m=0.01),  # two passes
    ],
    ids=['line', 'circle', 'raster', 'raster_even'],
)
def test_every_shape_is_continuous_in_the_plane_at_its_speed_and_ends_at_its_start(params: PathParams) -> None:
    dt = 1e-3
    done, positions, velocities = trace(params, dt)
    assert np.allclose(positions[:, 2], P0[2], atol=1e-12)  # in the plane normal to the axis
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    assert steps.max() <= params.speed_m_per_s * dt * (1 + 1e-9)  # no jump
    moving = ~done
    assert done[-1] and not done[0]
    assert np.allclose(np.linalg.norm(velocities[moving], axis=1), params.speed_m_per_s)
    assert not velocities[~moving].any()  # done: held, still
    assert np.allclose(positions[0], P0) and np.allclose(positions[-1], P0, atol=1e-12)
    # The velocity is the path's derivative (central differences), but at the corners.
    derivative = (positions[2:] - positions[:-2]) / (2 * dt)
    agree = np.linalg.norm(derivative - velocities[1:-1], axis=1) < 1e-4 * params.speed_m_per_s
    assert agree.mean() > 0.98


def test_the_shapes_sizes() -> None:
    _, line, _ = trace(replace(BASE, shape='line', length_m=0.06))
    assert (line[:, 0] - P0[0]).max() == pytest.approx(0.06) and np.allclose(line[:, 1], P0[1])
    _, circle, _ = trace(replace(BASE, shape='circle', radius_m=0.03))
    centre = P0 + np.array([0.03, 0.0, 0.0])
    assert np.allclose(np.linalg.norm(circle - centre, axis=1), 0.03)
    raster = replace(BASE, shape='raster', length_m=0.05, width_m=0.02, spacing_m=0.01)
    _, points, _ = trace(raster)
    assert (points[:, 0] - P0[0]).max() == pytest.approx(0.05) and (points[:, 1] - P0[1]).max() == pytest.approx(0.02)
    assert cycle_length_m(raster) == pytest.approx(3 * 0.05 + 0.02 + 0.05 + 0.02)  # three passes, the way back


def test_the_direction_is_taken_across_the_axis_and_one_along_it_is_refused() -> None:
    u, w = plane_axes(NORMAL, (1.0, 0.0, 0.5))
    assert np.allclose(u, [1.0, 0.0, 0.0]) and np.allclose(w, [0.0, 1.0, 0.0])
    with pytest.raises(ParamsError, match=r'path.direction = \[0.0, 0.0, 2.0\] is along the force axis'):
        plane_axes(NORMAL, (0.0, 0.0, 2.0))


def test_endless_cycles_never_end_and_a_raster_one_pass_wide_is_refused() -> None:
    endless = replace(BASE, shape='circle', radius_m=0.01, cycles=0)
    u, w = plane_axes(NORMAL, endless.direction)
    assert not path_at(endless, 1e4, P0, u, w)[2]
    with pytest.raises(ParamsError, match=re.escape('path.spacing_m = 0.05 m is wider than path.width_m = 0.02 m')):
        POSE_PATH.build({'path.shape': 'raster', 'path.width_m': 0.02, 'path.spacing_m': 0.05})
    assert math.isclose(POSE_PATH.defaults().path.speed_m_per_s, 0.02)


URDF = (Path(__file__).resolve().parents[3] / 'config' / 'sim_arm.urdf').read_text(encoding='utf-8')
HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])  # sim_arm's


def start(
    urdf: str = URDF, direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
) -> tuple[Chain, np.ndarray, np.ndarray]:
    chain = Chain(urdf, 'base_link', 'tool0')
    chain.update(HOME)
    u, w = plane_axes(chain.rotation @ np.array([0.0, 0.0, -1.0]), direction)
    return chain, u, w


def test_a_path_the_arm_can_run_is_accepted_and_one_out_of_reach_refused_naming_where() -> None:
    chain, u, w = start()
    for shape in SHAPES:
        assert path_problem(replace(BASE, shape=shape), chain, HOME, u, w) is None, shape
    # Two metres out along x from the tool at x = -0.49 m: past the arm's reach on the way.
    said = path_problem(replace(BASE, length_m=2.0), chain, HOME, u, w)
    assert said is not None and said.startswith('the arm cannot reach ') and "with the start's orientation" in said


def test_a_path_that_leaves_the_workspace_is_refused_before_it_begins() -> None:
    chain, u, w = start()
    x, y, z = chain.position
    plate = (x - 0.05, y - 0.05, z - 0.1, x + 0.05, y + 0.05, z + 0.1)  # 100 mm square about the tool
    assert path_problem(replace(BASE, length_m=0.04), chain, HOME, u, w, plate) is None
    said = path_problem(replace(BASE, length_m=0.1), chain, HOME, u, w, plate)
    assert said is not None and said.startswith('the path leaves path.workspace_m = [') and '52 mm along' in said


def test_a_path_that_takes_a_joint_within_the_margin_of_its_limit_is_refused_naming_it() -> None:
    # The shoulder's pan limited to +-0.1 rad (sim_arm's is +-2 pi): a line 0.2 m sideways turns it further.
    narrow = URDF.replace('lower="-6.283185307179586" upper="6.283185307179586"', 'lower="-0.1" upper="0.1"', 1)
    chain, u, w = start(narrow, (0.0, 1.0, 0.0))
    sideways = replace(BASE, direction=(0.0, 1.0, 0.0), length_m=0.2)
    said = path_problem(sideways, chain, HOME, u, w, margin_rad=0.02)
    assert said is not None and said.startswith('shoulder_pan_joint would be at ') and 'of its limit' in said, said
    assert path_problem(replace(sideways, length_m=0.01), chain, HOME, u, w, margin_rad=0.02) is None


@pytest.mark.parametrize('shape', SHAPES)
def test_with_a_ramp_each_leg_starts_and_stops_at_rest_and_the_speed_never_steps(shape: str) -> None:
    accel, dt = 0.05, 1e-3
    params = replace(BASE, shape=shape, length_m=0.05, width_m=0.02, spacing_m=0.01, accel_m_per_s2=accel)
    done, positions, velocities = trace(params, dt)
    speed = np.linalg.norm(velocities, axis=1)
    assert np.abs(np.diff(speed)).max() <= accel * dt * (1 + 1e-6)  # no step: at most the ramp
    assert speed.max() == pytest.approx(params.speed_m_per_s) and speed[0] == 0.0
    assert done[-1] and np.allclose(positions[-1], P0, atol=1e-12) and not velocities[done].any()
    # A leg's time: its length at the speed, and v / a more for the two half-ramps.
    legs = {'line': 2, 'circle': 1, 'raster': 7}[shape]
    ramps = legs * params.speed_m_per_s / accel
    assert duration_s(params) == pytest.approx(cycle_length_m(params) / params.speed_m_per_s + ramps)
    # At rest at every turn of a line or raster (the speed's local minima are zeros).
    if shape != 'circle':
        turns = (speed[1:-1] < speed[:-2]) & (speed[1:-1] <= speed[2:]) & ~done[1:-1]
        assert turns.sum() >= legs - 1 and speed[1:-1][turns].max() < accel * dt * 1.01


def test_a_leg_too_short_for_the_speed_ramps_up_and_down_in_a_triangle() -> None:
    params = replace(BASE, shape='line', length_m=0.002, speed_m_per_s=0.02, accel_m_per_s2=0.05)
    # 2 mm each way: a half-ramp to 20 mm/s takes 4 mm, so each leg peaks at sqrt(a L) = 10 mm/s.
    _, _, velocities = trace(params)
    assert np.linalg.norm(velocities, axis=1).max() == pytest.approx(math.sqrt(0.05 * 0.002), rel=1e-3)
    assert duration_s(params) == pytest.approx(2 * 2 * math.sqrt(0.002 / 0.05))

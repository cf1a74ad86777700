"""The surface normal's estimate (force_control.core.normal): the force less the friction along
the motion, filtered, rate-limited, learning only while sliding, tared as the reading is."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from force_control.config import load_controller
from force_control.core.normal import NormalEstimate, NormalParams
from force_control.errors import ParamsError

PARAMS = NormalParams(
    tracking=True, time_constant_s=0.2, max_rate_rad_per_s=math.radians(30.0), min_speed_m_per_s=0.002, tare_samples=10
)
DT = 0.002
# The sensor frame of a tool pointing down (tool0 at UR's home): x along the base's, z down.
DOWN = np.diag([1.0, -1.0, -1.0])
AXIS = np.array([0.0, 0.0, -1.0])  # up in the base: the outward normal of a table


def tilted(degrees: float) -> tuple[np.ndarray, np.ndarray]:
    """A surface tilted about y: its outward normal, and the tangent along x that climbs it."""
    a = math.radians(degrees)
    return np.array([-math.sin(a), 0.0, math.cos(a)]), np.array([math.cos(a), 0.0, math.sin(a)])


def slide(estimate: NormalEstimate, normal: np.ndarray, tangent: np.ndarray, samples: int, speed: float = 0.02,
          friction: float = 0.3, bias: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """Slide along ``tangent`` at ``speed`` pressing 10 N, Coulomb friction against the motion."""
    position, axis = np.zeros(3), np.zeros(3)
    for _ in range(samples):
        position = position + tangent * speed * DT
        force = 10.0 * normal - friction * 10.0 * tangent * (1.0 if speed > 0 else 0.0)
        sensed = DOWN.T @ force + (np.zeros(3) if bias is None else bias)
        estimate.update(sensed, DOWN, position, DT, True, axis)
    assert estimate.normal is not None
    assert np.allclose(axis, DOWN.T @ estimate.normal, rtol=0.0, atol=1e-15)  # the force axis, in the sensor frame
    return estimate.normal


def angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))


def test_sliding_it_finds_the_normal_whatever_the_friction() -> None:
    normal, tangent = tilted(5.0)
    for friction in (0.0, 0.3, 1.0):
        estimate = NormalEstimate(PARAMS, AXIS)
        found = slide(estimate, normal, tangent, 1000, friction=friction)  # 2 s: ten time constants
        assert angle(found, normal) < 0.01, friction


def test_it_starts_on_the_configured_axis_and_holds_at_rest_and_out_of_contact() -> None:
    normal, tangent = tilted(10.0)
    estimate = NormalEstimate(PARAMS, AXIS)
    at_rest = slide(estimate, normal, tangent, 500, speed=0.0)
    assert np.allclose(at_rest, [0.0, 0.0, 1.0]) and estimate.updates == 0
    estimate.update(DOWN.T @ (3.0 * tangent), DOWN, np.ones(3), DT, False, np.zeros(3))  # lifted off, moved
    assert np.allclose(estimate.normal, [0.0, 0.0, 1.0])


def test_a_press_into_the_surface_teaches_nothing() -> None:
    """Moving along the estimate (an approach, the law's press) is not a slide across it."""
    normal, _ = tilted(10.0)
    estimate = NormalEstimate(PARAMS, AXIS)
    slide(estimate, normal, np.array([0.0, 0.0, -1.0]), 500, speed=0.01)
    assert estimate.updates == 0


def test_it_turns_no_faster_than_its_limit() -> None:
    normal, tangent = tilted(60.0)
    estimate = NormalEstimate(dataclasses.replace(PARAMS, time_constant_s=0.001), AXIS)
    found = slide(estimate, normal, tangent, 101)  # 100 intervals, 0.2 s at 30 degrees/s: 6 degrees
    assert angle(found, np.array([0.0, 0.0, 1.0])) == pytest.approx(6.0, abs=1e-6)


def test_the_tare_takes_the_tools_weight_out_of_the_force_vector() -> None:
    weight = np.array([0.5, -2.0, 9.81])
    normal, tangent = tilted(5.0)
    estimate = NormalEstimate(PARAMS, AXIS)
    assert estimate.tare() is None  # no samples out of contact yet
    for _ in range(PARAMS.tare_samples):
        estimate.update(weight, DOWN, np.zeros(3), DT, False, np.zeros(3))
    assert np.allclose(estimate.tare(), weight)
    assert angle(slide(estimate, normal, tangent, 1000, bias=weight), normal) < 0.01


def test_tracking_on_an_interface_without_kinematics_is_refused_naming_it() -> None:
    with pytest.raises(ParamsError) as refused:
        load_controller(overrides={'normal.tracking': True, 'command_interface': 'velocity'})
    assert str(refused.value) == (
        "outer_force_controller parameters: normal.tracking = true needs the arm's kinematics: "
        "command_interface = 'velocity'; accepted: one of joint_positions, joint_velocities, twist with "
        'twist.follow_targets true, or normal.tracking false'
    )

"""The surface's normal, estimated online from what the arm feels and does (pure): ``normal.tracking``.

On a surface that is not where the loop started (tilted, curved), a force axis fixed in the
tool meets a ramp: sliding at v across a surface tilted by theta pushes the tool in at
``v sin(theta)``, and every law answers that ramp with a steady force error of about
``v sin(theta) / k_f``. With ``normal.tracking`` the joint interfaces turn the force axis onto
the surface's normal, estimated each sample in the base frame:

* **The measured force less the friction along the motion.** In contact the environment's
  force on the tool is ``F = N n + F_t``: the normal force along the outward normal n, and the
  friction in the surface's plane. While the tool slides, Coulomb's friction is along the
  tool's velocity v (against it), and v lies in the surface's plane, so
  ``F - (F . v^) v^ = N n``: the force less its part along the motion is along the normal.
  The tool's velocity is its own path's (the chain's position, sample to sample); the estimate
  learns only while its part across the estimate is fast enough: a press into the surface is
  not a slide across it.
* **What excites it.** Only sliding: at rest the static friction may point anywhere in the
  cone, and is not told from a tilt. Below ``normal.min_speed_m_per_s`` the estimate holds; out
  of contact it holds; before the first slide it is the configured ``force_axis``.
* **How fast it may turn.** The measured direction is filtered, first order with
  ``normal.time_constant_s`` (the force's noise and a friction that is not quite along the
  motion average out), and the estimate turns at most ``normal.max_rate_deg_per_s``: a snag or
  an edge does not swing the axis.

The tool's weight and the sensor's bias are taken out as the scalar reading's are, by
``~/tare``: the force vector's mean over the last ``tare_samples`` samples out of contact, in
the sensor frame (:meth:`NormalEstimate.tare`).

TTCA's compliance estimate, the law and the safety limits see the force along this axis only
(the normal component); the other five components of the pose follow the target, or hold.
Units SI; vectors in the base frame unless said.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.jit import kernel

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class NormalParams:
    """The normal's estimate (no defaults here: force_control.params holds them)."""

    tracking: bool  # the force axis follows the estimate (joint interfaces only)
    time_constant_s: float  # the measured direction's first-order filter
    max_rate_rad_per_s: float  # the estimate turns at most this fast
    min_speed_m_per_s: float  # slower than this, the friction's direction is unknown: the estimate holds
    tare_samples: int  # free-space samples averaged into the force's tare


class NormalEstimate:
    """The outward surface normal in the base frame, one :meth:`update` per controlled sample."""

    def __init__(self, params: NormalParams, force_axis: FloatArray) -> None:
        self.params = params
        self._axis = np.array(force_axis, dtype=float)  # the configured axis, in the sensor frame
        # The estimate: the configured axis carried to the base at the first sample, until a slide.
        self.normal: FloatArray | None = None
        self._tare = np.zeros(3)
        self._window: deque[FloatArray] = deque(maxlen=params.tare_samples)  # out of contact, for tare()
        self._last_position: FloatArray | None = None
        self.updates = 0  # samples that moved the estimate

    def warm_up(self) -> None:
        """Compile the estimate's kernel now, not on the first slide (as ControllerCore.warm_up)."""
        spare = np.array([0.0, 0.0, 1.0])
        normal_step(spare, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.eye(3), np.array([1e-3, 0.0, 0.0]),
                    np.zeros(3), 1e-3, 0.0, 1.0, 1.0, np.zeros(3))  # fmt: skip
        tared_along(spare, spare, spare)
        in_sensor_frame(np.eye(3), spare, np.zeros(3))

    def reset(self) -> None:
        """Back to the configured axis (a restart of the loop): the tare is kept."""
        self.normal = None
        self._last_position = None

    def reading(self, force_n: FloatArray, axis: FloatArray) -> float:
        """The sensor's force (its frame) less the tare, along ``axis`` (the sensor frame's)."""
        return float(tared_along(force_n, self._tare, axis))

    def tare(self) -> FloatArray | None:
        """Take the force's bias from the samples out of contact (None if too few yet); returns it."""
        if len(self._window) < (self._window.maxlen or 1):
            return None
        self._tare = np.mean(np.array(self._window), axis=0)
        return self._tare.copy()

    def update(
        self,
        force_sensor_n: FloatArray,
        rotation: FloatArray,
        position_m: FloatArray,
        interval_s: float,
        in_contact: bool,
        axis_out: FloatArray,
    ) -> FloatArray:
        """One sample: the sensor's force (its frame, untared), the sensor frame's rotation and
        position in the base frame (the chain's at the measured joints), the time since the
        sample before; returns the estimate, and writes it into ``axis_out`` in the sensor frame
        (the joint command's force axis for the next sample)."""
        p = self.params
        if self.normal is None:
            self.normal = rotation @ self._axis
        last, self._last_position = self._last_position, np.array(position_m, dtype=float)
        if not in_contact:
            self._window.append(np.array(force_sensor_n, dtype=float))
        if in_contact and last is not None and interval_s > 0.0:
            self.updates += normal_step(
                self.normal,
                force_sensor_n,
                self._tare,
                rotation,
                self._last_position,
                last,
                float(interval_s),
                p.min_speed_m_per_s,
                p.time_constant_s,
                p.max_rate_rad_per_s,
                axis_out,
            )
        else:
            in_sensor_frame(rotation, self.normal, axis_out)
        return self.normal


@kernel
def tared_along(force_sensor: FloatArray, tare: FloatArray, axis: FloatArray) -> float:
    """(force - tare) . axis, all in the sensor frame."""
    return float((force_sensor[0] - tare[0]) * axis[0] + (force_sensor[1] - tare[1]) * axis[1]
                 + (force_sensor[2] - tare[2]) * axis[2])  # fmt: skip


@kernel
def in_sensor_frame(rotation: FloatArray, normal: FloatArray, out: FloatArray) -> None:
    """``out`` = R^T normal: the base frame's ``normal`` in the sensor frame of rotation R."""
    for i in range(3):
        out[i] = rotation[0, i] * normal[0] + rotation[1, i] * normal[1] + rotation[2, i] * normal[2]


@kernel
def normal_step(
    normal: FloatArray,
    force_sensor: FloatArray,
    tare: FloatArray,
    rotation: FloatArray,
    position: FloatArray,
    last: FloatArray,
    interval_s: float,
    min_speed: float,
    time_constant_s: float,
    max_rate: float,
    axis_out: FloatArray,
) -> int:
    """One sample's estimate in contact, into ``normal`` (the module docstring's maths), and
    into ``axis_out`` in the sensor frame (:func:`in_sensor_frame`, compiled in): 1 if it
    moved, 0 if it held (no slide across it, or no push against the surface along it)."""
    # Learning needs a slide across the surface, not a press into it: the motion across the
    # estimate fast enough. The friction is along the whole motion, which lies on the surface.
    velocity = (position - last) / interval_s
    across = velocity - (velocity @ normal) * normal
    moved = 0
    if not math.sqrt(across @ across) < min_speed:
        force = rotation @ (force_sensor - tare)
        along = velocity / math.sqrt(velocity @ velocity)
        normal_force = force - (force @ along) * along
        size = math.sqrt(normal_force @ normal_force)
        # Only a push against the surface along this estimate teaches it anything.
        if not (size <= 0.0 or normal_force @ normal <= 0.0):
            blended = normal + min(interval_s / time_constant_s, 1.0) * (normal_force / size - normal)
            blended /= math.sqrt(blended @ blended)
            turn = math.acos(max(-1.0, min(1.0, float(blended @ normal))))
            limit = max_rate * interval_s
            if turn > limit:
                # Along the great circle toward the blend, by the limit.
                away = blended - (blended @ normal) * normal
                away /= math.sqrt(away @ away)
                blended = math.cos(limit) * normal + math.sin(limit) * away
            normal[:] = blended
            moved = 1
    in_sensor_frame(rotation, normal, axis_out)
    return moved

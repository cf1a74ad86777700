"""What a run that moved along a path measured (pure): the force error while the tool moved, how
far the tool strayed across its path, the contact it kept, and how close the force axis stayed
to the surface's normal (``normal.tracking``). The offline twin's arm runs and the polish demo's
bags give the arrays; the claims of config/experiments/arm_*sliding*.yaml test the figures.

The cruise is the samples at which the tool went at 90 % of the path's speed or more: the
sliding itself, away from the starts, stops and turns, where the speed ramps and the friction
turns over. The path is the task's (force_control.core.paths) in the plane through ``p0`` spanned by u and
w; the tool's distance across it is the distance, in that plane, from the streamed frame's
position to the nearest point of the path's curve (its polyline at 0.2 mm). Units SI, but the
figures' own (%, mm, degrees).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from force_control.core.paths import PathParams, polyline

FloatArray = npt.NDArray[np.float64]
LEARNING_S = 0.5  # the normal's first slide, left out of cruise_normal_angle_max_deg


def cross_track_m(points: FloatArray, curve: FloatArray) -> FloatArray:
    """Each point's (N x 2) distance to the nearest segment of the polyline ``curve`` (M x 2)."""
    a, b = curve[:-1], curve[1:]
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-30)
    out = np.empty(len(points))
    for start in range(0, len(points), 2048):  # chunks: N x M at a time
        p = points[start : start + 2048, None, :]
        f = np.clip(np.sum((p - a) * ab, axis=2) / length2, 0.0, 1.0)
        nearest = a + f[..., None] * ab
        out[start : start + 2048] = np.sqrt(np.min(np.sum((p - nearest) ** 2, axis=2), axis=1))
    return out


def force_while_moving(error_n: FloatArray, normal_force_n: FloatArray) -> tuple[float, float, int]:
    """The force error's RMS and peak (N) over the samples while the tool moved, and the
    contacts lost there (the true normal force going to 0)."""
    lost = int(np.sum(np.diff((normal_force_n > 0.0).astype(int)) < 0))
    return _rms(error_n), float(np.max(np.abs(error_n))), lost


def _rms(values: FloatArray) -> float:
    return math.sqrt(float(np.mean(values**2)))


def moving_metrics(
    error_n: FloatArray,
    desired_n: FloatArray,
    normal_force_n: FloatArray,
    tool_m: FloatArray,
    dt_s: float,
    path: PathParams,
    start: tuple[FloatArray, FloatArray, FloatArray],
    true_normal: FloatArray | None = None,
    estimate: FloatArray | None = None,
) -> dict[str, Any]:
    """The figures of the samples while the tool moved (rows of the same samples): the force
    error and f_d (N), the true normal force (N), the streamed frame's position (N x 3, base
    frame); the path and where it began (p0, u, w); with ``normal.tracking`` the true surface
    normal and the estimate (N x 3 each)."""
    if not len(error_n):
        return {'moving_samples': 0}
    scale = float(np.mean(np.abs(desired_n)))
    p0, u, w = start
    offset = tool_m - p0
    across = cross_track_m(np.column_stack([offset @ u, offset @ w]), polyline(path, 2e-4))
    rms, peak, lost = force_while_moving(error_n, normal_force_n)
    speed = np.linalg.norm(np.gradient(tool_m, dt_s, axis=0), axis=1)
    at_speed = speed >= 0.9 * path.speed_m_per_s
    cruise = error_n[at_speed]
    result: dict[str, Any] = {
        'moving_samples': len(error_n),
        'moving_rms_pct': 100.0 * rms / scale,
        'moving_peak_pct': 100.0 * peak / scale,
        'cross_track_rms_mm': 1e3 * _rms(across),
        'cross_track_max_mm': 1e3 * float(np.max(across)),
        'contacts_lost': lost,
        'cruise_samples': len(cruise),
        'cruise_rms_pct': 100.0 * _rms(cruise) / scale if len(cruise) else None,
        'cruise_peak_pct': 100.0 * float(np.max(np.abs(cruise))) / scale if len(cruise) else None,
    }
    if true_normal is not None and estimate is not None:
        cosine = np.clip(np.sum(true_normal * estimate, axis=1), -1.0, 1.0)
        angle = np.degrees(np.arccos(cosine))
        known = np.isfinite(angle)
        result['normal_angle_rms_deg'] = _rms(angle[known])
        result['normal_angle_max_deg'] = float(np.max(angle[known]))
        # Once learned: from half a second of motion on (normal.time_constant_s 0.2 s: a start
        # 5 degrees off is 0.4 off by then), the first slide's learning left out.
        learned = np.arange(len(angle)) * dt_s >= LEARNING_S
        cruising = known & at_speed & learned
        result['cruise_normal_angle_max_deg'] = float(np.max(angle[cruising])) if cruising.any() else None
    return result

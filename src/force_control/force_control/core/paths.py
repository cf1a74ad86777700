"""A task's path on the surface, as a task node streams it (pure): a line back and forth, a
circle, a raster over a rectangle, at a constant speed, from where the tool is.

The path lies in the plane through the start position ``p0`` normal to the force axis ``n`` (in
the base frame, where the tool pressed when the path began): ``u`` is ``direction`` with its
part along ``n`` taken out, and ``w = n x u``. Each shape is a curve of arc length s from p0,
travelled at ``speed_m_per_s`` for ``cycles`` times (0: for ever), then held at its end. With
``accel_m_per_s2`` each leg - a line's way out and back, a raster's side between corners, the
circle's whole run - ramps its speed up from rest and down to rest at that acceleration (a
trapezoid, or a triangle on a leg too short to reach the speed), so the tool never reverses or
stops at once:

* ``line``: out along u for ``length_m`` and back to p0;
* ``circle``: a circle of ``radius_m`` through p0, its centre at p0 + r u, counter-clockwise
  about n, starting along w;
* ``raster``: passes of ``length_m`` along u, ``spacing_m`` apart along w, over a width of
  ``width_m``, alternating in direction (a boustrophedon), and back along the edges to p0.

:func:`path_at` gives the position and velocity at time t since the start; the orientation is
the start's, held (the target's rotation is the caller's R0). :func:`path_problem` walks the arm
along a cycle before it begins, and says why it cannot be run (a joint limit on the way, out
of reach, out of the workspace given). Units SI.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.chain import Chain
from force_control.core.laws import FLAG_CONTACT
from force_control.errors import ParamsError
from force_control.protocol import STATE_FIELDS

FloatArray = npt.NDArray[np.float64]

SHAPES = ('line', 'circle', 'raster')


@dataclass(frozen=True)
class PathParams:
    """A path's shape and size (the pose_path table holds the defaults and bounds)."""

    shape: str
    speed_m_per_s: float
    length_m: float  # line: out and back; raster: each pass
    radius_m: float  # circle
    width_m: float  # raster: across the passes
    spacing_m: float  # raster: between passes
    direction: tuple[float, float, float]  # in the base frame, projected on the surface's plane
    cycles: int  # 0: for ever
    accel_m_per_s2: float = 0.0  # the speed's ramp at each start, stop and turn (0: none, a step)


def plane_axes(normal: FloatArray, direction: tuple[float, float, float]) -> tuple[FloatArray, FloatArray]:
    """(u, w): ``direction`` in the plane normal to ``normal`` (unit), and ``normal x u``; a
    ParamsError if the direction is along the normal."""
    n = np.asarray(normal, dtype=float) / float(np.linalg.norm(normal))
    d = np.asarray(direction, dtype=float)
    u = d - (d @ n) * n
    size = float(np.linalg.norm(u))
    if size < 1e-6 * max(float(np.linalg.norm(d)), 1e-300):
        msg = (
            f'path.direction = {list(direction)!r} is along the force axis {list(np.round(n, 6))!r} in the base '
            'frame: it gives the path no direction on the surface; accepted: a direction across the axis'
        )
        raise ParamsError(msg)
    u /= size
    w = np.asarray(np.cross(n, u), dtype=np.float64)
    return u, w


def _corners(params: PathParams) -> list[tuple[float, float]]:
    """The raster's (along u, along w) corners from p0 and back to it."""
    passes = max(1, math.floor(params.width_m / params.spacing_m + 1e-9) + 1)
    points = [(0.0, 0.0)]
    for k in range(passes):
        across = k * params.spacing_m
        along = params.length_m if k % 2 == 0 else 0.0
        if k:
            points.append((points[-1][0], across))
        points.append((along, across))
    if points[-1][0] != 0.0:  # an odd count of passes ends at the far side: back along the edge
        points.append((0.0, points[-1][1]))
    points.append((0.0, 0.0))
    return points


def cycle_length_m(params: PathParams) -> float:
    """The arc length of one cycle of the path (m)."""
    if params.shape == 'line':
        return 2.0 * params.length_m
    if params.shape == 'circle':
        return 2.0 * math.pi * params.radius_m
    corners = _corners(params)
    return sum(math.dist(a, b) for a, b in itertools.pairwise(corners))


def _legs(params: PathParams) -> list[float]:
    """The lengths of a line's or raster's legs of one cycle, each run from rest to rest (a
    circle runs on without stopping: :func:`_timed_legs`)."""
    if params.shape == 'line':
        return [params.length_m, params.length_m]
    return [leg for a, b in itertools.pairwise(_corners(params)) if (leg := math.dist(a, b)) > 0.0]


def _ramped(tau: float, length: float, speed: float, accel: float) -> tuple[float, float, float]:
    """(distance, speed, the leg's duration) ``tau`` into a leg of ``length`` run from rest to
    rest at most at ``speed``, ramping at ``accel`` (0: no ramp; a length of inf: no end)."""
    if accel <= 0.0:
        return min(tau * speed, length), speed if tau * speed < length else 0.0, length / speed
    ramp_t, ramp_d = speed / accel, speed * speed / (2.0 * accel)
    if length >= 2.0 * ramp_d:
        peak, cruise_t = speed, (length - 2.0 * ramp_d) / speed
    else:  # too short to reach the speed: a triangle
        peak, ramp_t, ramp_d, cruise_t = math.sqrt(accel * length), math.sqrt(length / accel), length / 2.0, 0.0
    duration = 2.0 * ramp_t + cruise_t
    if tau <= 0.0:
        return 0.0, 0.0, duration
    if tau < ramp_t:
        return 0.5 * accel * tau * tau, accel * tau, duration
    if tau < ramp_t + cruise_t:
        return ramp_d + peak * (tau - ramp_t), peak, duration
    if tau < duration:
        left = duration - tau
        return length - 0.5 * accel * left * left, accel * left, duration
    return length, 0.0, duration


def _timed_legs(params: PathParams) -> list[tuple[float, float]]:
    """Each run from rest to rest, as (length, duration): a line's or raster's legs of one
    cycle, or the circle's one run of all its cycles (of no end for ``cycles`` 0)."""
    v, a = params.speed_m_per_s, params.accel_m_per_s2
    if params.shape == 'circle':  # continuous: one ramp up at the start, one down at the end
        total = params.cycles * cycle_length_m(params) if params.cycles > 0 else math.inf
        return [(total, _ramped(0.0, total, v, a)[2])]
    return [(leg, _ramped(0.0, leg, v, a)[2]) for leg in _legs(params)]


def duration_s(params: PathParams) -> float:
    """How long the path runs, its ramps included (inf for ``cycles`` 0)."""
    if params.cycles <= 0:
        return math.inf
    timed = _timed_legs(params)
    return sum(d for _, d in timed) * (1 if params.shape == 'circle' else params.cycles)


def travel_at(params: PathParams, t_s: float) -> tuple[float, float, bool]:
    """How far along the path (m, from the first cycle's start), at what speed, and whether it
    is done, ``t_s`` after it began."""
    t = max(t_s, 0.0)
    cycle = cycle_length_m(params)
    v, a = params.speed_m_per_s, params.accel_m_per_s2
    timed = _timed_legs(params)
    if params.shape == 'circle':
        ((total, duration),) = timed
        s, speed, _ = _ramped(t, total, v, a)
        return s, speed, params.cycles > 0 and t >= duration
    period = sum(d for _, d in timed)
    k = math.floor(t / period)
    if params.cycles > 0 and k >= params.cycles:
        return params.cycles * cycle, 0.0, True
    tau, s = t - k * period, k * cycle
    for leg, duration in timed:
        if tau < duration:
            along, speed, _ = _ramped(tau, leg, v, a)
            return s + along, speed, False
        tau -= duration
        s += leg
    return s, 0.0, False  # at the cycle's very end (rounding): its start, at rest


def _place(params: PathParams, s: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The point ``s`` along one cycle (0 ... its length) and the direction of travel there, as
    (along u, along w) pairs."""
    if params.shape == 'line':
        out = s <= params.length_m
        return ((s if out else 2.0 * params.length_m - s), 0.0), ((1.0 if out else -1.0), 0.0)
    if params.shape == 'circle':
        r = params.radius_m
        angle = s / r
        return (r - r * math.cos(angle), r * math.sin(angle)), (math.sin(angle), math.cos(angle))
    corners = _corners(params)
    for a, b in itertools.pairwise(corners):
        leg = math.dist(a, b)
        if leg > 0 and (s <= leg or b == corners[-1]):
            f = min(s / leg, 1.0)
            return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])), ((b[0] - a[0]) / leg, (b[1] - a[1]) / leg)
        s -= leg
    return corners[-1], (0.0, 0.0)  # pragma: no cover - a raster always has a leg


def _marks(length: float, step_m: float) -> list[float]:
    """Even marks from 0 to ``length`` at most ``step_m`` apart, both ends included."""
    steps = max(1, math.ceil(length / step_m))
    return [length * k / steps for k in range(steps + 1)]


def polyline(params: PathParams, step_m: float = 1e-3) -> FloatArray:
    """One cycle of the path as points (along u, along w) at most ``step_m`` apart, its corners among them."""
    length = cycle_length_m(params)
    marks = set(_marks(length, step_m))
    if params.shape != 'circle':
        marks |= set(itertools.accumulate(_legs(params), initial=0.0))
    return np.array([_place(params, min(s, length))[0] for s in sorted(marks)])


def path_at(
    params: PathParams, t_s: float, p0: FloatArray, u: FloatArray, w: FloatArray
) -> tuple[FloatArray, FloatArray, bool]:
    """Position and velocity at ``t_s`` since the path began (base frame), and whether it is done."""
    travelled, speed, done = travel_at(params, t_s)
    cycle = cycle_length_m(params)
    s = cycle if done else travelled % cycle
    (along, across), (du, dw) = _place(params, s)
    return p0 + along * u + across * w, (0.0 if done else speed) * (du * u + dw * w), done


def path_problem(
    params: PathParams,
    chain: Chain,
    joints_rad: FloatArray,
    u: FloatArray,
    w: FloatArray,
    workspace_m: tuple[float, ...] = (),
    margin_rad: float = 0.0,
    step_m: float = 0.002,
) -> str | None:
    """Why the path cannot be run from the tool's pose at ``joints_rad``, or None: a point of its
    first cycle outside ``workspace_m`` (x, y, z min then max, base frame; empty: anywhere), or
    one the arm reaches only within ``margin_rad`` of a joint's limit (past the controller's
    arm.joint_limit_margin_rad, which would stop it there) or not at all, the start's
    orientation held.
    The arm is walked along the path every ``step_m`` by damped least squares from the start
    (the way the controller's joint command follows it, closely enough to find a limit on it)."""
    joints = np.array(joints_rad, dtype=float)
    chain.update(joints)
    p0, r0 = chain.position.copy(), chain.rotation.copy()
    for s in _marks(cycle_length_m(params), step_m):
        (along, across), _ = _place(params, s)
        goal = p0 + along * u + across * w
        where = f'{s * 1e3:.4g} mm along the path, at [{", ".join(f"{v:.4g}" for v in goal)}] m'
        if workspace_m and not all(workspace_m[i] <= goal[i] <= workspace_m[3 + i] for i in range(3)):
            box = ', '.join(f'{v:g}' for v in workspace_m)
            return f'the path leaves path.workspace_m = [{box}] m {where}'
        for _ in range(20):
            error = np.concatenate([goal - chain.position, chain.rotation_error(r0)])
            if np.linalg.norm(error[:3]) < 1e-5 and np.linalg.norm(error[3:]) < 1e-4:
                break
            jacobian = chain.jacobian
            joints += jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-6 * np.eye(6), error)
            chain.update(joints)
        else:
            return f"the arm cannot reach {where} with the start's orientation"
        over = (joints < chain.lower_rad + margin_rad) | (joints > chain.upper_rad - margin_rad)
        if over.any():
            i = int(np.argmax(over))
            limit = chain.lower_rad[i] if joints[i] < chain.lower_rad[i] + margin_rad else chain.upper_rad[i]
            return (
                f'{chain.joint_names[i]} would be at {joints[i]:.4g} rad, within {margin_rad:g} rad of its limit '
                f'{limit:.4g} rad, {where}'
            )
    return None


_FLAGS, _STOP = STATE_FIELDS.index('flags'), STATE_FIELDS.index('stop')


class PathStream:
    """What the task node ``pose_path`` streams, without ROS (the node and the arm's offline twin
    both run it): the path begins once the controller has been in contact, unbroken, for
    ``settle_ns``, from the tool's pose then (:func:`path_problem` first: a path it refuses is
    never streamed); its clock runs only while the controller is in contact and not stopped, at
    most two stream periods a tick (a late tick slows the path instead of making it jump); at its
    end it holds the end. :attr:`notices` collects what the node says: (level, words)."""

    def __init__(
        self,
        params: PathParams,
        force_axis: tuple[float, float, float],
        settle_ns: int,
        rate_hz: float,
        workspace_m: tuple[float, ...] = (),
        margin_rad: float = 0.0,
    ) -> None:
        self.params = params
        self.force_axis = np.array(force_axis, dtype=float)
        self.settle_ns = settle_ns
        self.period_ns = round(1e9 / rate_hz)  # how often :meth:`tick` is meant to be called
        self.max_step_s = 2.0 / rate_hz
        self.workspace_m, self.margin_rad = workspace_m, margin_rad
        self.running = False  # the controller in contact and not stopped, at its last state
        self._running_since_ns: int | None = None
        self.start: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None  # p0, R0, u, w
        self.path_s = 0.0  # the path's own clock: how long it has run in contact
        self._last_ns: int | None = None
        self.failed = False
        self.began_ns: int | None = None  # when the path began, and when it was done (the caller's clock)
        self.done_ns: int | None = None
        self.notices: list[tuple[str, str]] = []
        self._next_ns = 0  # when the next tick is due, on samples' clocks (:meth:`due`)

    def due(self, sample_ns: int) -> bool:
        """Whether a tick is due at the sample stamped ``sample_ns``, for a caller that ticks on
        samples (sim time, the offline twin): the first sample at or past each multiple of the
        period, so the schedule is the same wherever the caller began."""
        if sample_ns < self._next_ns:
            return False
        self._next_ns = (sample_ns // self.period_ns + 1) * self.period_ns
        return True

    def controller_state(self, now_ns: int, in_contact: bool, stopped: bool) -> None:
        """The controller's state, as it arrives (``now_ns``: the node's clock then; under sim
        time, the state's stamp)."""
        self.running = in_contact and not stopped
        if not self.running:
            self._running_since_ns = None
        elif self._running_since_ns is None:
            self._running_since_ns = now_ns

    def controller_row(self, stamp_ns: int, state: Sequence[float] | FloatArray) -> None:
        """:meth:`controller_state` from one of the controller's state rows
        (force_control.protocol.STATE_FIELDS) of the sample stamped ``stamp_ns``."""
        flags, stop = int(state[_FLAGS]), state[_STOP]
        self.controller_state(stamp_ns, bool(flags & FLAG_CONTACT), stop != 0)

    def tick(
        self, now_ns: int, chain: Chain, joints_rad: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """The target to stream now - position, rotation (the start's), velocity, base frame - or
        None while the path has not begun (or was refused). ``chain``: the arm's, from the base
        frame to the streamed frame; ``joints_rad``: its newest measured joints."""
        if self.failed:
            return None
        if self.start is None:
            since = self._running_since_ns
            if not self.running or since is None or now_ns - since < self.settle_ns:
                return None
            chain.update(joints_rad)
            p0, r0 = chain.position.copy(), chain.rotation.copy()
            try:
                u, w = plane_axes(r0 @ self.force_axis, self.params.direction)
            except ParamsError as exc:
                self._fail(f'{exc}: nothing is streamed')
                return None
            problem = path_problem(self.params, chain, joints_rad, u, w, self.workspace_m, self.margin_rad)
            if problem is not None:
                self._fail(f'refused the path: {problem}; nothing is streamed, the tool holds where it is')
                return None
            self.start = (p0, r0, u, w)
            self.began_ns = now_ns
            where = ', '.join(f'{v:.4f}' for v in p0)
            settle = f'{self.settle_ns / 1e9:g} s'
            self.notices.append(
                ('info', f'in contact with {chain.tip_frame} at [{where}] m for {settle}: the path begins')
            )
        elif self.running and self._last_ns is not None:
            self.path_s += min(max(now_ns - self._last_ns, 0) / 1e9, self.max_step_s)
        self._last_ns = now_ns
        p0, r0, u, w = self.start
        position, velocity, done = path_at(self.params, self.path_s, p0, u, w)
        if not self.running:
            velocity = np.zeros(3)  # paused: the target stays where the path is
        if done and self.done_ns is None:
            self.done_ns = now_ns
            self.notices.append(('info', f'the path is done after {self.path_s:.3f} s: holding its end'))
        return position, r0, velocity

    def _fail(self, said: str) -> None:
        self.failed = True
        self.notices.append(('error', said))

"""The pose_path parameter table: one row per ROS parameter of the ``pose_path`` task node, and
the PosePathConfig the rows build (force_control.paramspec.Table). No ROS imports."""

from __future__ import annotations

from dataclasses import dataclass

from force_control.core.command import unit_axis
from force_control.core.paths import SHAPES, PathParams, PathStream
from force_control.errors import ParamsError
from force_control.paramspec import Fill, ParamSpec, Table, Values

POSE_PATH_NODE = 'pose_path'


@dataclass(frozen=True)
class PosePathConfig:
    """What pose_path streams, for which controller, along which axis."""

    path: PathParams
    rate_hz: float
    controller: str  # the controller node whose ~/target_pose and ~/target_twist it streams to
    base_frame: str
    tool_frame: str
    force_axis: tuple[float, float, float]  # in tool_frame: the surface's normal, as the controller's
    robot_description_file: str
    timeout_ns: int  # no robot description or joint state this long: said, and nothing streamed
    settle_ns: int  # the controller in contact this long, unbroken, before the path begins
    workspace_m: tuple[float, ...]  # x, y, z min then max in base_frame; empty: anywhere
    joint_limit_margin_rad: float  # a path that takes a joint this close to its limit is refused

    def stream(self) -> PathStream:
        """What the node streams (the node, and the arm's offline twin, run it)."""
        return PathStream(
            self.path, self.force_axis, self.settle_ns, self.rate_hz, self.workspace_m, self.joint_limit_margin_rad
        )


POSE_PATH_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('path.shape', str, 'line', 'line (out and back), circle, or raster', choices=SHAPES,
              read_only=True, fills=('path.shape',)),
    ParamSpec('path.speed_m_per_s', float, 0.02, 'the speed along the path', 'm/s', 1e-4, 1.0,
              read_only=True, fills=('path.speed_m_per_s',)),
    ParamSpec('path.accel_m_per_s2', float, 0.05,
              "the speed's ramp up from rest and down to rest at each start, stop and turn (a line's ends, a "
              "raster's corners): the friction turns over gradually; 0: none, the speed steps", 'm/s^2',
              0.0, 100.0, read_only=True, fills=('path.accel_m_per_s2',)),
    ParamSpec('path.length_m', float, 0.1, 'line: how far out (and back); raster: each pass', 'm', 1e-4, 2.0,
              read_only=True, fills=('path.length_m',)),
    ParamSpec('path.radius_m', float, 0.03, 'circle: its radius (the start on it, the centre along path.direction)',
              'm', 1e-4, 1.0, read_only=True, fills=('path.radius_m',)),
    ParamSpec('path.width_m', float, 0.04, 'raster: the width the passes cover, across path.direction', 'm',
              0.0, 2.0, read_only=True, fills=('path.width_m',)),
    ParamSpec('path.spacing_m', float, 0.01, 'raster: between passes', 'm', 1e-4, 1.0,
              read_only=True, fills=('path.spacing_m',)),
    ParamSpec('path.direction', list, [1.0, 0.0, 0.0],
              'the path\'s first direction in base_frame, taken across the force axis (projected on the surface)',
              read_only=True, fills=(Fill('path.direction', lambda v: tuple(float(x) for x in v)),)),
    ParamSpec('path.cycles', int, 1, 'how many times the path is run (0: for ever); then its end is held',
              '', 0, 1_000_000, read_only=True, fills=('path.cycles',)),
    ParamSpec('settle_s', float, 0.5,
              'the controller in contact this long, unbroken, before the path begins (its force settled '
              'at f_d first; 0: at the first contact)', 's', 0.0, 60.0,
              read_only=True, fills=(Fill('settle_ns', lambda s: round(s * 1e9)),)),
    ParamSpec('path.workspace_m', list, [],
              'where the path may go, in base_frame: [x_min, y_min, z_min, x_max, y_max, z_max] (the part, '
              'the plate); a path leaving it is refused before it begins; empty: anywhere', 'm',
              read_only=True, fills=(Fill('workspace_m', lambda v: tuple(float(x) for x in v)),)),
    ParamSpec('joint_limit_margin_rad', float, 0.02,
              "a path that takes a joint this close to its URDF limit is refused before it begins (the "
              "controller's arm.joint_limit_margin_rad, where it stops)", 'rad', 0.0, 1.0,
              read_only=True, fills=('joint_limit_margin_rad',)),
    ParamSpec('rate_hz', float, 100.0, 'how often a target is streamed', 'Hz', 1.0, 2000.0,
              read_only=True, fills=('rate_hz',)),
    ParamSpec('controller', str, 'outer_force_controller',
              'the controller node streamed to: its ~/target_pose and ~/target_twist, and its ~/state '
              '(the path begins once it is in contact)', read_only=True, fills=('controller',)),
    ParamSpec('base_frame', str, 'base_link',
              "the arm's base frame, the targets' frame (the controller's arm.base_frame)",
              read_only=True, fills=('base_frame',)),
    ParamSpec('tool_frame', str, 'tool0', "the frame whose pose is streamed (the controller's sensor_frame_id)",
              read_only=True, fills=('tool_frame',)),
    ParamSpec('force_axis', list, [0.0, 0.0, -1.0], "the force axis in tool_frame (the controller's force_axis)",
              read_only=True, fills=(Fill('force_axis', lambda v: unit_axis('force_axis', v)),)),
    ParamSpec('robot_description_file', str, '',
              "the arm's URDF file; empty: the /robot_description topic", read_only=True,
              fills=('robot_description_file',)),
    ParamSpec('timeout_s', float, 5.0, 'no robot description or joint state this long after start: said once',
              's', 1e-3, 1e4, read_only=True, fills=(Fill('timeout_ns', lambda s: round(s * 1e9)),)),
)  # fmt: skip


def check_workspace(config: PosePathConfig, _: Values) -> None:
    box = config.workspace_m
    if box and (len(box) != 6 or not all(lo < hi for lo, hi in zip(box[:3], box[3:], strict=True))):
        msg = (
            f'path.workspace_m = {list(box)!r}: accepted: [] or six numbers [x_min, y_min, z_min, x_max, y_max, '
            'z_max] (m, base_frame), each min below its max'
        )
        raise ParamsError(msg)


def check_raster(config: PosePathConfig, _: Values) -> None:
    path = config.path
    if path.shape == 'raster' and path.spacing_m > path.width_m > 0:
        msg = (
            f'path.spacing_m = {path.spacing_m:g} m is wider than path.width_m = {path.width_m:g} m: '
            'the raster would be one pass; accepted: a spacing at most the width (or width 0 for one pass)'
        )
        raise ParamsError(msg)


POSE_PATH: Table[PosePathConfig] = Table(
    POSE_PATH_NODE, POSE_PATH_PARAMS, PosePathConfig, (check_raster, check_workspace)
)

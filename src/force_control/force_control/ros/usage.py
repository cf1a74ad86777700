"""What a node's executable prints for ``--help``/``-h``: its usage, topics and params files.

Asked before any ROS set-up (force_control.ros.loop.run_node): ``-h`` before ``--ros-args``
is the user's, after it rcl's; a node must not start (nor a recorder create a bag) to answer.
The params files named are the installed ones (share/<package>/config), found through the
ament index when a prefix is on ``AMENT_PREFIX_PATH``, else by their place in the package.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

HELP_FLAGS = ('-h', '--help')


@dataclass(frozen=True)
class NodeUsage:
    """One executable's help: ``topics`` are (direction, name, type) rows, ``params_files``
    file names in its package's config/."""

    executable: str
    package: str
    summary: str
    topics: tuple[tuple[str, str, str], ...]
    params_files: tuple[str, ...] = ()
    example: str = ''


def wants_help(argv: Sequence[str]) -> bool:
    """``argv`` (with the program name first) asks for help outside ``--ros-args``."""
    ours = list(argv[1:])
    if '--ros-args' in ours:
        ours = ours[: ours.index('--ros-args')]
    return any(arg in HELP_FLAGS for arg in ours)


def config_path(package: str, name: str) -> Path:
    """Where ``package`` installed config/``name`` (or, run from the source tree, where it is)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(package)) / 'config' / name
    except (ImportError, LookupError, ValueError, OSError):  # not installed (no AMENT_PREFIX_PATH, or not in it)
        return Path(__file__).resolve().parents[3] / package / 'config' / name  # src/<package>/config


def help_text(usage: NodeUsage) -> str:
    lines = [
        f'usage: {usage.executable} [-h] [--ros-args [-p NAME:=VALUE] [--params-file FILE] [-r FROM:=TO] ...]',
        '',
        usage.summary.strip(),
        '',
        'topics (relative names remap with -r; ros2 topic list shows them):',
    ]
    width = max(len(name) for _, name, _ in usage.topics)
    lines += [f'  {direction:<10} {name:<{width}}  {kind}' for direction, name, kind in usage.topics]
    if usage.params_files:
        lines += ['', 'params files to start from (--ros-args --params-file FILE):']
        lines += [f'  {config_path(usage.package, name)}' for name in usage.params_files]
    lines += [
        '',
        f'parameters: every one with its range and unit in `ros2 param describe /{usage.executable} NAME` '
        '(or force_param describe) once it runs, and in doc/parameters.md.',
    ]
    if usage.example:
        lines += ['', 'example:', f'  {usage.example}']
    lines += ['', 'Ctrl-C or SIGTERM stops it cleanly (a second one changes nothing).']
    return '\n'.join(lines)

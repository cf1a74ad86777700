"""The node graph as data: which nodes, from which packages, with which params files.

``config/graph.yaml`` is the one description of the graph; the supervisor
(sim_stage.graph.supervisor) and the launch files (launch/*.launch.py) both build their node
lists from it through :func:`launch_nodes`, so what ``make demo`` starts here is exactly what
``ros2 launch sim_stage force_graph.launch.py`` starts on a full ROS install.
No ROS imports: the launch files and the tests use it as plain Python.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from force_control.errors import ForceControlError
from force_control.paramspec import ParamValue, yaml_file
from sim_stage.config_dir import default_config_dir

MODES = ('realtime', 'lockstep')
RECORDER, CONTROLLER, STAGE = 'bag_recorder', 'outer_force_controller', 'sim_stage'
GRAPH_FILE = 'graph.yaml'  # the stage's graph; arm_graph.yaml the simulated arm's (force_experiment demo --arm)
DEMO_PARAMS_FILE = 'sine_test.yaml'  # the run's own file of make demo and the launch file's default


class GraphSpecError(ForceControlError):
    """config/graph.yaml is missing or malformed."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph as graph.yaml describes it."""

    name: str
    package: str
    executable: str
    params_files: tuple[str, ...]
    lockstep_parameters: tuple[tuple[str, ParamValue], ...] = ()


@dataclass(frozen=True)
class LaunchNode:
    """One node as it is to be started: the fields a launch_ros ``Node`` action takes."""

    name: str
    package: str
    executable: str
    params_files: tuple[Path, ...]  # in order; later files win
    parameters: tuple[tuple[str, ParamValue], ...] = ()  # given on top of the files

    def ros_arguments(self) -> list[str]:
        """The node's command-line arguments (what ``ros2 run`` would pass after ``--ros-args``)."""
        args = ['--ros-args']
        for path in self.params_files:
            args += ['--params-file', str(path)]
        for name, value in self.parameters:
            text = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()
            args += ['-p', f'{name}:={text}']
        return args


def installed_package_config(config_dir: Path) -> Callable[[str], Path] | None:
    """Where each package's params files are for ``config_dir``: beside an installed one
    (share/sim_stage/config: share/<package>/config), or beside the source tree's own
    (src/sim_stage/config: src/<package>/config); None for a directory that holds every
    package's files itself (the repository's config/)."""
    if config_dir.parent.name == 'sim_stage' and config_dir.parents[1].name == 'src':
        source = config_dir.parents[1]
        return lambda package: source / package / 'config'
    if len(config_dir.parts) < 3 or config_dir.parts[-3] != 'share':
        return None
    share = config_dir.parents[1]

    def package_config(package: str) -> Path:
        sibling = share / package / 'config'  # one prefix for every package (a venv, a merged install)
        if sibling.is_dir():
            return sibling
        try:  # colcon's isolated install: install/<package>/share/<package>
            from ament_index_python.packages import get_package_share_directory

            return Path(get_package_share_directory(package)) / 'config'
        except (ImportError, LookupError, ValueError):
            return sibling

    return package_config


def load_graph(path: Path | None = None) -> tuple[NodeSpec, ...]:
    """The nodes of ``graph.yaml`` (default: the package's), in start order."""
    path = path or default_config_dir() / 'graph.yaml'
    try:
        document: Any = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        msg = f'{path}: cannot read the graph description ({exc})'
        raise GraphSpecError(msg) from None
    entries = document.get('nodes') if isinstance(document, dict) else None
    if not isinstance(entries, list) or not entries:
        msg = f'{path}: expected a top-level "nodes:" list'
        raise GraphSpecError(msg)
    nodes = []
    for i, entry in enumerate(entries):
        try:
            nodes.append(
                NodeSpec(
                    name=str(entry['name']),
                    package=str(entry['package']),
                    executable=str(entry['executable']),
                    params_files=tuple(str(f) for f in entry.get('params_files') or ()),
                    lockstep_parameters=tuple(dict(entry.get('lockstep_parameters') or {}).items()),
                )
            )
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            msg = f'{path}: node {i} needs name, package and executable ({exc!r} missing or wrong)'
            raise GraphSpecError(msg) from None
    names = [n.name for n in nodes]
    if len(set(names)) != len(names):
        msg = f'{path}: node names repeat: {names}'
        raise GraphSpecError(msg)
    return tuple(nodes)


def launch_nodes(
    mode: str,
    config_dir: Path,
    extra_params_files: Sequence[Path] = (),
    nodes: Sequence[NodeSpec] | None = None,
    package_config: Callable[[str], Path] | None = None,
    graph_file: str = GRAPH_FILE,
) -> list[LaunchNode]:
    """What to start for ``mode``: each node with its params files, then the run's own ones.

    Every params file must be readable YAML (:func:`check_params_file`), or nothing starts.
    ``config_dir`` holds graph.yaml; each node's files are looked up in
    ``package_config(package)`` (an installed package's share/<package>/config; by default
    found from ``config_dir``, :func:`installed_package_config`) or in ``config_dir`` itself
    (the repository's config/, which links every package's files).
    """
    if mode not in MODES:
        msg = f'mode {mode!r}: expected one of {", ".join(MODES)}'
        raise GraphSpecError(msg)
    nodes = load_graph(config_dir / graph_file) if nodes is None else nodes
    package_config = package_config or installed_package_config(config_dir)

    def params_path(package: str, name: str) -> Path:
        """A graph's params file: ``name`` in the node's package's config/, or ``other:name`` in
        package ``other``'s (the controller is given the simulated stage's figures)."""
        if ':' in name:
            package, name = name.split(':', 1)
        return (package_config(package) if package_config else config_dir) / name

    launched = [
        LaunchNode(
            name=node.name,
            package=node.package,
            executable=node.executable,
            params_files=(*(params_path(node.package, name) for name in node.params_files), *extra_params_files),
            parameters=node.lockstep_parameters if mode == 'lockstep' else (),
        )
        for node in nodes
    ]
    for path in dict.fromkeys(p for node in launched for p in node.params_files):
        check_params_file(path)
    return launched


def check_params_file(path: Path) -> None:
    """GraphSpecError naming ``path`` unless it is a readable YAML file: refused before anything
    starts, as a node refuses it (exit status 2), not passed on for every node to skip."""
    try:
        yaml_file(Path(path))
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        msg = f'params file {path}: cannot be read ({reason}); nothing was started'
        raise GraphSpecError(msg) from None
    except yaml.YAMLError as exc:
        msg = f'params file {path}: not YAML ({str(exc).splitlines()[0]}); nothing was started'
        raise GraphSpecError(msg) from None

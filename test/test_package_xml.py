"""Each package.xml declares what its code imports, so that rosdep on a full ROS install
(`rosdep install --from-paths src`) installs everything the nodes and tools need."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET

import pytest

from conftest import REPO

# The rosdep key of each third-party module the packages import (rosdistro's rosdep/*.yaml).
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'numba': 'python3-numba',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'rosbags': 'python3-rosbags-pip',
    # rosdistro has no key for mcap alone; mcap-ros2-support (pip) installs it, and mcap
    # brings the chunk codecs it reads with.
    'mcap': 'mcap-ros2-support',
    'lz4': 'mcap-ros2-support',
    'zstandard': 'mcap-ros2-support',
    'mujoco': 'python3-mujoco-pip',
    'pinocchio': 'pinocchio',
}
# Modules imported only where installed, for an optional feature (the value says which); a
# package.xml cannot say "optional", so they are no exec_depend.
OPTIONAL = {'pyarrow': 'force_bag export --format parquet'}
# Imported by name at run time, not by an import statement: the recorder and the player load
# each recorded type's class (force_control_bags.ros.message_types), the controller's state among them.
# numba's np.linalg (the joint interfaces' kernel) loads scipy's LAPACK when it compiles.
DYNAMIC = {'force_control_bags': {'force_control_msgs'}, 'force_control': {'python3-scipy'}}
# ROS packages: the module is the package, and the package is its own key.
ROS_PACKAGES = {
    'force_control',
    'force_control_bags',
    'force_control_msgs',
    'rclpy',
    'std_msgs',
    'geometry_msgs',
    'sensor_msgs',
    'diagnostic_msgs',
    'std_srvs',
    'rosgraph_msgs',
    'rcl_interfaces',
    'builtin_interfaces',
    'ament_index_python',
    'launch',
    'launch_ros',
}
# The ament_python packages whose code is scanned (force_control_msgs, ament_cmake, has none:
# test/test_msgs_package.py checks its package.xml).
PACKAGES = ('force_control', 'force_control_bags', 'sim_stage')


def imported_modules(package: str) -> set[str]:
    """Top-level modules imported anywhere in a package's code and launch files."""
    root = REPO / 'src' / package
    names: set[str] = set()
    for path in [*(root / package).rglob('*.py'), *(root / 'launch').glob('*.py')]:
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names.add(node.module.split('.')[0])
    return names


def exec_depends(package: str) -> set[str]:
    tree = ET.parse(REPO / 'src' / package / 'package.xml')
    return {e.text.strip() for tag in ('exec_depend', 'depend') for e in tree.getroot().iter(tag) if e.text}


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_an_exec_depend(package: str) -> None:
    modules = imported_modules(package) - set(sys.stdlib_module_names) - {'__future__', package} - set(OPTIONAL)
    unknown = modules - set(ROSDEP_KEYS) - ROS_PACKAGES
    assert not unknown, f'{package} imports {sorted(unknown)}: give each its rosdep key here'
    needed = {ROSDEP_KEYS.get(m, m) for m in modules}
    assert 'rclpy' in needed or package == 'sim_stage'
    missing = needed - exec_depends(package)
    assert not missing, f'{package}/package.xml lacks exec_depend on {sorted(missing)}'


@pytest.mark.parametrize('package', PACKAGES)
def test_every_exec_depend_is_imported(package: str) -> None:
    """Exactly what the code imports: a dependency left behind by a move (the bag stack in the
    controller's package) would make every arm install it."""
    modules = imported_modules(package) - set(sys.stdlib_module_names) - {'__future__', package} - set(OPTIONAL)
    needed = {ROSDEP_KEYS.get(m, m) for m in modules} | DYNAMIC.get(package, set())
    extra = exec_depends(package) - needed
    assert not extra, f'{package}/package.xml declares {sorted(extra)}, which nothing in it imports'


def test_the_imports_are_found_at_all() -> None:
    """The scan itself sees the imports it must (a scan that found nothing would pass above)."""
    assert {'rclpy', 'numpy', 'geometry_msgs'} <= imported_modules('force_control')
    assert {'rclpy', 'mcap', 'matplotlib', 'force_control'} <= imported_modules('force_control_bags')
    assert {'rclpy', 'numpy', 'launch_ros', 'force_control'} <= imported_modules('sim_stage')


def test_the_controller_package_carries_no_bag_stack() -> None:
    """An arm installs force_control alone: the recorder, the bag format and the plots are
    force_control_bags', with matplotlib, rosbags and mcap."""
    assert not imported_modules('force_control') & {'force_control_bags', 'matplotlib', 'rosbags', 'mcap'}


def test_the_bench_depends_on_the_product() -> None:
    assert {'force_control', 'force_control_bags'} <= exec_depends('sim_stage')
    assert 'sim_stage' not in exec_depends('force_control') | exec_depends('force_control_bags')
    assert 'force_control_bags' not in exec_depends('force_control')


@pytest.mark.parametrize('package', ['force_control', 'sim_stage'])
def test_each_package_holds_its_configuration_itself(package: str) -> None:
    """A package copied alone into a workspace keeps its params files: they are its own files,
    not links to the repository's config/ (which links to them instead, for the README's
    commands)."""
    config = REPO / 'src' / package / 'config'
    assert config.is_dir() and not config.is_symlink()
    files = [p for p in config.rglob('*') if not p.is_dir()]
    assert files and not [p for p in files if p.is_symlink()], [p for p in files if p.is_symlink()]


def test_the_repositorys_config_links_every_packages_files() -> None:
    linked = {p.name: p.resolve() for p in (REPO / 'config').iterdir()}
    owned = {
        p.name: p for package in ('force_control', 'sim_stage') for p in (REPO / 'src' / package / 'config').iterdir()
    }
    assert linked == owned

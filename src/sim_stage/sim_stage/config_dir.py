"""Where sim_stage's config/ directory is, for every part that reads a file from it (the graph
files, the arm's URDF): the source tree's, else the installed share/sim_stage/config. No ROS
imports but ament_index's lookup of an installed package.
"""

from __future__ import annotations

from pathlib import Path


def default_config_dir() -> Path:
    """config/ of the source tree, else the installed share/sim_stage/config."""
    source = Path(__file__).resolve().parents[1] / 'config'  # src/sim_stage/config
    if (source / 'graph.yaml').is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return source
    return Path(get_package_share_directory('sim_stage')) / 'config'

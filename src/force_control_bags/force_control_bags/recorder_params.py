"""The bag_recorder parameter table: one row per ROS parameter of the ``bag_recorder`` node."""

from __future__ import annotations

from force_control.paramspec import ParamSpec

RECORDER_NODE_NAME = 'bag_recorder'

RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('output_dir', str, 'bags', 'directory the bag directory is created in', read_only=True),
    ParamSpec('bag_name', str, '', "the bag directory's name (default rosbag2_<date>-<time>)", read_only=True),
    ParamSpec(
        'topics',
        str,
        '',
        'comma-separated topics to record (default: the whole graph, '
        '/clock, /diagnostics and /parameter_events included)',
        read_only=True,
    ),
    ParamSpec('compression', str, 'none', 'chunk compression', choices=('none', 'zstd', 'lz4'), read_only=True),
    ParamSpec(
        'chunk_size',
        int,
        786432,
        'uncompressed chunk size (what a SIGKILL can lose)',
        'byte',
        1024,
        1 << 30,
        read_only=True,
    ),
    ParamSpec(
        'discovery_period_s',
        float,
        0.2,
        'how often new topics and nodes are looked for',
        's',
        0.01,
        60.0,
        read_only=True,
    ),
    ParamSpec('record_parameters', bool, True, "store every node's parameters in the bag", read_only=True),
)

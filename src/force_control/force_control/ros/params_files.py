"""The params files a node was started with, and their sections that look meant for it.

rcl applies a params file's section to the node whose name it matches and silently skips the
rest: a section for ``/outer_force_contoller`` runs the controller on its defaults with no
word said. A node cannot tell another node's section from a misspelling of its own in
general (one file often serves the whole graph), but a section whose name is a near miss of
the node's own, and that matches no node at all, is almost surely the latter: the node says so
once at start.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from pathlib import Path

import yaml

# How alike (difflib's ratio) a section's name and the node's must be to call it a misspelling.
NEAR_MISS = 0.8


def params_files(argv: Sequence[str]) -> list[Path]:
    """The ``--params-file`` arguments inside ``--ros-args`` of ``argv``."""
    files: list[Path] = []
    inside = False
    for i, arg in enumerate(argv):
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside and arg == '--params-file' and i + 1 < len(argv):
            files.append(Path(argv[i + 1]))
    return files


def misspelt_sections(argv: Sequence[str], node_name: str) -> list[str]:
    """One line per section of ``argv``'s params files that matches no node but nearly names
    ``node_name`` (fully qualified): what to warn of. Unreadable files are rcl's to refuse."""
    own = node_name.strip('/')
    lines = []
    for path in params_files(argv):
        try:
            document = yaml.safe_load(path.read_text(encoding='utf-8'))
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            continue
        if not isinstance(document, dict):
            continue
        for key in document:
            section = str(key).strip('/')
            if '*' in section or section == own:
                continue
            if difflib.SequenceMatcher(None, section, own).ratio() >= NEAR_MISS:
                lines.append(
                    f'params file {path}: section {key!r} matches no node and looks like a misspelling of '
                    f'this node, /{own}: none of its parameters are applied'
                )
    return lines

"""Message definitions and type hashes as the message packages install them (no rclpy).

A bag needs, per message type, the ``.msg`` text with every dependency appended (the MCAP
schema rosbag2 writes) and the type's RIHS01 hash. Both are read from the installed
``<prefix>/share/<pkg>/msg/<Type>.msg`` and ``<Type>.json`` of the ROS prefixes on
``AMENT_PREFIX_PATH`` (the venv's prefix if unset), so a bag describes exactly the types the
publishers use.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from force_control.errors import ForceControlError

SEPARATOR = '=' * 80
PRIMITIVES = frozenset(
    {
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
        'wstring',
    }
)


class MessageDefinitionError(ForceControlError):
    """A message type's definition or hash is not installed."""


def prefixes() -> list[Path]:
    """The install prefixes searched for message definitions."""
    paths = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return paths or [Path(sys.prefix)]


def split_type(type_name: str) -> tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    msg = f'{type_name!r} is not a message type name like pkg/msg/Type'
    raise MessageDefinitionError(msg)


def _find(package: str, name: str, suffix: str) -> Path:
    for prefix in prefixes():
        path = prefix / 'share' / package / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    msg = f'no installed {package}/msg/{name}{suffix} under {", ".join(map(str, prefixes()))}'
    raise MessageDefinitionError(msg)


def msg_text(type_name: str) -> str:
    """The installed .msg text of a type."""
    package, name = split_type(type_name)
    return _find(package, name, '.msg').read_text(encoding='utf-8')


def field_types(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text, as 'pkg/Type' (unqualified: ``package``)."""
    found: list[str] = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        tokens = line.split(None, 1)
        if len(tokens) < 2:
            continue
        type_token, rest = tokens
        if '=' in rest and ' ' not in rest.split('=', 1)[0].strip():
            continue  # a constant, TYPE NAME=VALUE
        base = type_token.split('[', 1)[0].split('<=', 1)[0]
        if base in PRIMITIVES:
            continue
        dependency = base if '/' in base else f'{package}/{base}'
        if dependency not in found:
            found.append(dependency)
    return found


@dataclass(frozen=True)
class MessageDefinition:
    """What a bag records about one type."""

    type_name: str  # pkg/msg/Type
    schema_text: str  # the .msg text, then each dependency after a separator line
    type_hash: str  # RIHS01_...


@cache
def definition(type_name: str) -> MessageDefinition:
    """The schema text and type hash of ``type_name``, as rosbag2's MCAP plugin writes them.

    The root's installed .msg text, then for each dependency (depth first, each type's
    dependencies in sorted order, each once) a newline, a line of 80 '=', ``MSG: pkg/Type`` and
    that type's .msg text.
    """
    package, name = split_type(type_name)
    full_name = f'{package}/msg/{name}'
    root = msg_text(full_name)
    seen: set[str] = set()
    parts = [root]

    def visit(text: str, owner: str) -> None:
        for dependency in sorted(set(field_types(text, owner))):
            if dependency in seen:
                continue
            seen.add(dependency)
            dependency_text = msg_text(dependency)
            parts.append(f'\n{SEPARATOR}\nMSG: {dependency}\n{dependency_text}')
            visit(dependency_text, split_type(dependency)[0])

    visit(root, package)
    return MessageDefinition(full_name, ''.join(parts), type_hash(full_name))


def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash of ``type_name`` from its installed .json."""
    package, name = split_type(type_name)
    data = json.loads(_find(package, name, '.json').read_text(encoding='utf-8'))
    full = f'{package}/msg/{name}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry['hash_string'])
    msg = f'{full}.json has no type hash for {full}'
    raise MessageDefinitionError(msg)

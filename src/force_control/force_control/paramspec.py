"""Parameter spec tables: one row per ROS parameter, shared by the nodes and the YAML loaders.

A node declares its ROS parameters from its table (type, default, range, read_only,
description), and the offline tools validate a ``--params-file`` against the same table, so
a value that a node would reject is rejected offline with the same reason. This module is
pure (no rclpy); sim_stage builds its own tables with it.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import yaml

from force_control.errors import ParamsError

ParamValue = bool | int | float | str | list[float]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, type, default, accepted range or choices, and its documentation."""

    name: str
    kind: type  # bool, int, float, str or list (a list of floats)
    default: ParamValue
    doc: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def accepted(self) -> str:
        """Say in words which values are accepted (used in every error message)."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.kind is bool:
            return 'true or false'
        if self.kind is list:
            return 'a list of finite numbers'
        if self.kind is str:
            return 'a string'
        lo = '-inf' if self.minimum is None else f'{self.minimum:g}'
        hi = 'inf' if self.maximum is None else f'{self.maximum:g}'
        noun = 'an integer' if self.kind is int else 'a finite number'
        return f'{noun} in [{lo}, {hi}]'

    def check(self, value: object) -> ParamValue:
        """Return ``value`` converted to this parameter's type, or raise ParamsError saying why."""
        where = f'parameter {self.name!r}'
        if value is None:
            msg = f'{where} has no value; expected {self.accepted()}'
            raise ParamsError(msg)
        if self.kind is bool:
            if not isinstance(value, bool):
                msg = f'{where} = {value!r} is not {self.accepted()}'
                raise ParamsError(msg)
            return value
        if self.kind is str:
            if not isinstance(value, str):
                msg = f'{where} = {value!r} is not {self.accepted()}'
                raise ParamsError(msg)
            if self.choices and value not in self.choices:
                msg = f'{where} = {value!r} is not {self.accepted()}'
                raise ParamsError(msg)
            return value
        if self.kind is list:
            if not isinstance(value, list | tuple) or not all(_is_number(v) for v in value):
                msg = f'{where} = {value!r} is not {self.accepted()}'
                raise ParamsError(msg)
            floats = [float(v) for v in value]
            if not all(math.isfinite(v) for v in floats):
                msg = f'{where} = {value!r} is not {self.accepted()}'
                raise ParamsError(msg)
            return floats
        if not _is_number(value) or (self.kind is int and not isinstance(value, int)):
            msg = f'{where} = {value!r} is not {self.accepted()}'
            raise ParamsError(msg)
        numeric = cast(float, value)
        if self.kind is float and isinstance(value, int):
            # ROS types a YAML 1 as an integer; the nodes take it as the float it exactly is
            # (force_control.ros.parameters.declare), and so does every offline tool.
            exact = exact_float(value)
            if exact is None:
                msg = f'{where} = {value!r} is an integer no double holds exactly ({self.accepted()})'
                raise ParamsError(msg)
            numeric = exact
        number = int(numeric) if self.kind is int else float(numeric)
        if not math.isfinite(number):
            msg = f'{where} = {value!r} is not {self.accepted()}'
            raise ParamsError(msg)
        if (self.minimum is not None and number < self.minimum) or (self.maximum is not None and number > self.maximum):
            msg = f'{where} = {value!r} is out of range: expected {self.accepted()}'
            raise ParamsError(msg)
        return number


def require_number(
    name: str,
    value: float,
    error: type[Exception] = ParamsError,
    *,
    minimum: float = -math.inf,
    maximum: float = math.inf,
    exclusive_minimum: bool = False,
    finite: bool = True,
) -> None:
    """Raise ``error`` naming ``name``, ``value`` and the accepted range unless value is in it.

    The dataclasses of the pure core validate themselves with this, so a bad value is caught
    with the same kind of message whether it came from a params file, a node or Python.
    """
    low_ok = value > minimum if exclusive_minimum else value >= minimum
    if low_ok and value <= maximum and (math.isfinite(value) or not finite):
        return
    bracket = '(' if exclusive_minimum else '['
    noun = 'a finite number' if finite else 'a number'
    msg = f'{name} = {value!r} must be {noun} in {bracket}{minimum:g}, {maximum:g}]'
    raise error(msg)


def exact_float(value: int) -> float | None:
    """The float that is exactly the integer ``value``, or None (2**53 + 1 has none)."""
    as_float = float(value)
    return as_float if int(as_float) == value else None


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def unknown_parameter(source: str, name: str, known: Iterable[str]) -> str:
    """The message for a parameter ``name`` that no row of the table has (a typo, mostly)."""
    known = sorted(known)
    close = difflib.get_close_matches(str(name), known, n=1)  # a damaged file can make a key a number
    return (
        f'{source}: unknown parameter {name!r}'
        + (f' (did you mean {close[0]!r}?)' if close else '')
        + f'; known parameters: {", ".join(known)}'
    )


def validate(table: Iterable[ParamSpec], values: Mapping[str, object], source: str) -> dict[str, ParamValue]:
    """Check ``values`` against ``table``; return the full set (defaults filled in).

    Unknown keys, wrong types, NaN/Inf and out-of-range values raise ParamsError naming the
    key, the value and the accepted range, so nothing is half-run on a bad file.
    """
    specs = {spec.name: spec for spec in table}
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ParamsError(unknown_parameter(source, unknown[0], specs))
    result: dict[str, ParamValue] = {name: spec.default for name, spec in specs.items()}
    for name, value in values.items():
        try:
            result[name] = specs[name].check(value)
        except ParamsError as exc:
            msg = f'{source}: {exc}'
            raise ParamsError(msg) from None
    return result


def _flatten(tree: Mapping[str, object], prefix: str = '') -> dict[str, object]:
    """Flatten nested mappings the way ROS does: {'a': {'b': 1}} -> {'a.b': 1}."""
    flat: dict[str, object] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f'{name}.'))
        else:
            flat[name] = value
    return flat


def read_params_file(path: Path, node_name: str) -> dict[str, object]:
    """Read the ``ros__parameters`` of ``node_name`` from a ROS 2 params file (flattened).

    The file format is the one ``--ros-args --params-file`` takes; the wildcard node ``/**``
    applies too, with the named node's values taking precedence. A node absent from the
    file yields an empty mapping.
    """
    try:
        tree = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as exc:
        msg = f'{path}: cannot read params file: {exc.strerror}'
        raise ParamsError(msg) from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        msg = f'{path}: not valid YAML: {exc}'.splitlines()[0]
        raise ParamsError(msg) from None
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        msg = f'{path}: expected a mapping of node names to ros__parameters'
        raise ParamsError(msg)
    values: dict[str, object] = {}
    for key in ('/**', node_name, f'/{node_name}'):
        section = tree.get(key)
        if section is None:
            continue
        if not isinstance(section, dict) or set(section) != {'ros__parameters'}:
            msg = f'{path}: section {key!r} must hold exactly one key, ros__parameters'
            raise ParamsError(msg)
        params = section['ros__parameters']
        if not isinstance(params, dict):
            msg = f'{path}: {key}.ros__parameters must be a mapping'
            raise ParamsError(msg)
        values.update(_flatten(params))
    return values


def load(table: Iterable[ParamSpec], node_name: str, paths: Iterable[Path] = ()) -> dict[str, ParamValue]:
    """Defaults, overlaid by each params file in order (later files win), validated."""
    merged: dict[str, object] = {}
    sources = []
    for path in paths:
        merged.update(read_params_file(Path(path), node_name))
        sources.append(str(path))
    return validate(table, merged, ', '.join(sources) or 'defaults')


def markdown_table(table: Iterable[ParamSpec]) -> str:
    """The parameter table as Markdown (for the README and ``--help``)."""
    lines = ['| parameter | default | unit | accepted | live | description |', '|---|---|---|---|---|---|']
    for spec in table:
        live = 'no' if spec.read_only else 'yes'
        lines.append(f'| `{spec.name}` | `{spec.default!r}` | {spec.unit} | {spec.accepted()} | {live} | {spec.doc} |')
    return '\n'.join(lines)


class Values:
    """Typed read access to a validated parameter set (what the converters to dataclasses use)."""

    def __init__(self, values: Mapping[str, ParamValue]) -> None:
        self._values = dict(values)

    def number(self, name: str) -> float:
        value = self._values[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            msg = f'parameter {name!r} = {value!r} is not a number'
            raise ParamsError(msg)
        return float(value)

    def integer(self, name: str) -> int:
        value = self._values[name]
        if isinstance(value, bool) or not isinstance(value, int):
            msg = f'parameter {name!r} = {value!r} is not an integer'
            raise ParamsError(msg)
        return value

    def text(self, name: str) -> str:
        value = self._values[name]
        if not isinstance(value, str):
            msg = f'parameter {name!r} = {value!r} is not a string'
            raise ParamsError(msg)
        return value

    def flag(self, name: str) -> bool:
        value = self._values[name]
        if not isinstance(value, bool):
            msg = f'parameter {name!r} = {value!r} is not true/false'
            raise ParamsError(msg)
        return value

    def numbers(self, name: str) -> list[float]:
        value = self._values[name]
        if not isinstance(value, list):
            msg = f'parameter {name!r} = {value!r} is not a list of numbers'
            raise ParamsError(msg)
        return [float(x) for x in value]

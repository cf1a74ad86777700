"""Parameter tables: one row per ROS parameter, the one place a parameter is written.

A row has the shape of a generate_parameter_library entry (name, type, default, description,
unit, bounds or choices, read-only: ``gpl_yaml`` writes a table in that library's YAML) plus
``fills``: the field(s) of the node's frozen configuration its value becomes, each with a
converter where the unit or form differs. A node declares its ROS parameters from its rows,
the offline tools validate a ``--params-file`` against the same rows, and
:meth:`Table.build` turns a value set into the configuration generically: the rows' own
checks, then the construction (every field of the configuration filled by exactly one row, or
left at its dataclass default where it has one), then the table's cross-parameter checks -
the only validation there is, so a value a node would reject is rejected offline with the
same reason. Why a Python table and not a YAML
file: rows refer to the core's constants (the law names, the maximum multisine size) and
converters, mypy checks them, and the compiled kernels' cache stamp hashes Python sources.
This module is pure (no rclpy); sim_stage builds its own tables with it.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import typing
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar, cast

import yaml

from force_control.errors import ForceControlError, ParamsError

ParamValue = bool | int | float | str | list[float]
Config = TypeVar('Config')


@dataclass(frozen=True)
class Fill:
    """Where a row's value goes: a dotted field path of the configuration (``law.k_f``), and
    the converter from the parameter's unit or form to the field's (None: the value itself).

    ``uses``: other rows whose values the converter takes after this row's (a field that
    depends on several parameters, such as where the stage starts).
    """

    path: str
    convert: Callable[..., object] | None = None
    uses: tuple[str, ...] = ()


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, type, default, accepted range or choices, its documentation, and
    the configuration fields it fills (none: the node reads it by name, or a check does)."""

    name: str
    kind: type  # bool, int, float, str or list (a list of floats)
    default: ParamValue
    doc: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    fills: tuple[str | Fill, ...] = ()

    def targets(self) -> Iterator[Fill]:
        """The fields this row fills, each as a Fill."""
        for target in self.fills:
            yield target if isinstance(target, Fill) else Fill(target)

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

    The stage's models (built outside a node too) validate themselves with this, with the same
    kind of message a row's check gives.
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


_PARSED: dict[tuple[str, int, int], object] = {}  # parsed files by (path, mtime, size): see yaml_file


def yaml_file(path: Path) -> object:
    """``path`` parsed as YAML, a deep copy of the last parse while the file is unchanged (an
    experiment reads each of its params files once per case: the parse was most of its loading).
    OSError, UnicodeDecodeError and yaml.YAMLError as from reading and parsing it."""
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _PARSED:
        if len(_PARSED) > 256:
            _PARSED.clear()
        _PARSED[key] = yaml.safe_load(path.read_text(encoding='utf-8'))
    return copy.deepcopy(_PARSED[key])


def read_params_file(path: Path, node_name: str) -> dict[str, object]:
    """Read the ``ros__parameters`` of ``node_name`` from a ROS 2 params file (flattened).

    The file format is the one ``--ros-args --params-file`` takes; the wildcard node ``/**``
    applies too, with the named node's values taking precedence. A node absent from the
    file yields an empty mapping.
    """
    try:
        tree = yaml_file(path)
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
    """Typed read access to a validated parameter set (what the cross checks and the nodes read)."""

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


Check = Callable[[Any, Values], None]


@dataclass(frozen=True)
class Table(Generic[Config]):
    """A node's parameter rows, the frozen configuration they build, and its cross-parameter checks.

    ``root`` is a frozen dataclass whose fields are filled by the rows (nested dataclass fields
    by dotted paths); each check takes the built configuration and the validated values and
    raises ParamsError naming what is wrong and what is accepted.
    """

    node: str
    rows: tuple[ParamSpec, ...]
    root: type[Config]
    checks: tuple[Check, ...] = ()

    def build(self, values: Mapping[str, object]) -> Config:
        """The configuration of a value set: the rows' checks, construction, then the cross checks."""
        source = f'{self.node} parameters'
        checked = validate(self.rows, values, source)
        try:
            config = construct(self.root, self.rows, checked)
        except ForceControlError as exc:  # a converter's refusal (a non-unit axis, say)
            msg = f'{source}: {exc}'
            raise ParamsError(msg) from None
        given = Values(checked)
        for check in self.checks:
            check(config, given)
        return config

    def load(self, paths: Iterable[Path] = (), overrides: Mapping[str, object] | None = None) -> Config:
        """The configuration from the defaults, params files (in order) and explicit overrides."""
        values: dict[str, object] = dict(load(self.rows, self.node, paths))
        values.update(overrides or {})
        return self.build(values)

    def defaults(self) -> Config:
        """The configuration every row's default gives."""
        return self.build({})


def construct(root: type[Config], rows: Iterable[ParamSpec], values: Mapping[str, ParamValue]) -> Config:
    """``root`` built from validated ``values``: each field from the row that fills it.

    A field no row fills keeps its dataclass default; one without a default that no row
    fills, a field filled twice and a path no field has are errors of the table (TypeError),
    found the first time it builds.
    """
    targets: dict[str, object] = {}
    for spec in rows:
        for fill in spec.targets():
            if fill.path in targets:
                msg = f'two rows fill {fill.path!r} (the second: {spec.name!r})'
                raise TypeError(msg)
            value = values[spec.name]
            used_values = (values[name] for name in fill.uses)
            targets[fill.path] = value if fill.convert is None else fill.convert(value, *used_values)
    used: set[str] = set()
    config = _construct(root, '', targets, used)
    if unknown := sorted(set(targets) - used):
        msg = f'{root.__name__} has no field {unknown[0]!r} for a row to fill'
        raise TypeError(msg)
    return config


def _construct(cls: type[Config], prefix: str, targets: Mapping[str, object], used: set[str]) -> Config:
    hints = typing.get_type_hints(cls)
    fields: dict[str, object] = {}
    for item in dataclasses.fields(cast(Any, cls)):
        path = prefix + item.name
        kind = hints[item.name]
        if path in targets:
            fields[item.name] = targets[path]
            used.add(path)
        elif (
            dataclasses.is_dataclass(kind)
            and isinstance(kind, type)
            and any(target.startswith(f'{path}.') for target in targets)
        ):
            fields[item.name] = _construct(kind, f'{path}.', targets, used)
        elif item.default is dataclasses.MISSING and item.default_factory is dataclasses.MISSING:
            msg = f'no row fills {cls.__name__}.{item.name} ({path!r})'
            raise TypeError(msg)
    return cls(**fields)


_GPL_TYPES = {bool: 'bool', int: 'int', float: 'double', str: 'string', list: 'double_array'}


def gpl_yaml(table: Table[Any]) -> str:
    """The rows as generate_parameter_library's YAML (``<node>: {name: {type, default_value, ...}}``),
    nested by the dots of the names, as that library writes a parameter struct."""
    tree: dict[str, Any] = {}
    for spec in table.rows:
        entry: dict[str, Any] = {
            'type': _GPL_TYPES[spec.kind],
            'default_value': spec.default,
            'description': spec.doc + (f' [{spec.unit}]' if spec.unit else ''),
            'read_only': spec.read_only,
        }
        validators: dict[str, Any] = {}
        if spec.choices:
            validators['one_of<>'] = [list(spec.choices)]
        elif spec.minimum is not None and spec.maximum is not None:
            validators['bounds<>'] = [spec.minimum, spec.maximum]
        elif spec.minimum is not None:
            validators['gt_eq<>'] = [spec.minimum]
        elif spec.maximum is not None:
            validators['lt_eq<>'] = [spec.maximum]
        if validators:
            entry['validation'] = validators
        *groups, leaf = spec.name.split('.')
        node = tree
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = entry
    return yaml.safe_dump({table.node: tree}, sort_keys=False, width=120)

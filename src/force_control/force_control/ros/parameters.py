"""ROS side of the parameter tables: declare them on a node and vet changes against them.

``declare`` turns each ParamSpec row into a declared parameter with a ParameterDescriptor
(description, FloatingPointRange/IntegerRange, read_only, the accepted choices), so rclpy
itself enforces types, ranges and read-only-ness and ``ros2 param describe`` tells a user
what is accepted. ``ParameterGuard`` adds what rclpy cannot check - NaN, choices and
cross-field rules - in the on-set callback, rejecting with a reason and changing nothing, and
hands the accepted full value set to the node after the set.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any, cast

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from force_control.errors import ForceControlError, ParamsError
from force_control.paramspec import ParamSpec, ParamValue, exact_float, unknown_parameter
from force_control.ros.rclpy_internals import parameter_overrides

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one table row."""
    text = spec.doc + (f' [{spec.unit}]' if spec.unit else '') + f'; accepted: {spec.accepted()}'
    result = ParameterDescriptor(
        name=spec.name,
        type=_TYPES[spec.kind],
        description=text,
        read_only=spec.read_only,
        additional_constraints=spec.accepted(),
    )
    if spec.kind is float:
        low = -math.inf if spec.minimum is None else spec.minimum
        high = math.inf if spec.maximum is None else spec.maximum
        result.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    elif spec.kind is int and spec.minimum is not None and spec.maximum is not None:
        result.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    return result


def plain(value: Any) -> ParamValue:
    """A parameter value as a plain Python value (arrays become lists)."""
    if isinstance(value, array.array | tuple):
        return [float(v) for v in value]
    return cast(ParamValue, value)


def declare(node: Node, table: Iterable[ParamSpec]) -> dict[str, ParamValue]:
    """Declare every row on ``node`` (overrides from --params-file/-p apply); return the values."""
    values: dict[str, ParamValue] = {}
    overrides = parameter_overrides(node)
    for spec in table:
        default = spec.default
        # `-p k_f:=1` is an integer to rcl: taken as the float it exactly is, as a live set is.
        given = overrides.get(spec.name)
        if given is not None:
            overrides[spec.name] = as_declared(spec, given)
        try:
            if spec.kind is list:
                # rclpy types a parameter by its default, and an empty list's as a byte array
                # (`ros2 param describe` said so): declare the type, writable, then the default
                # if no params file or -p gave a value, then the row's descriptor (read-only).
                final = descriptor(spec)
                writable = descriptor(spec)
                writable.read_only = False
                node.declare_parameter(spec.name, Parameter.Type.DOUBLE_ARRAY, writable)
                if node.get_parameter_or(spec.name).type_ is Parameter.Type.NOT_SET:
                    numbers = [float(x) for x in default]  # type: ignore[union-attr]
                    node.set_parameters([Parameter(spec.name, Parameter.Type.DOUBLE_ARRAY, numbers)])
                node.set_descriptor(spec.name, final)
            else:
                node.declare_parameter(spec.name, default, descriptor(spec))
        except (ParameterException, InvalidParameterTypeException, InvalidParameterValueException) as exc:
            hint = ' (write a float with a decimal point, e.g. 1.0)' if spec.kind is float else ''
            msg = f'parameter {spec.name!r}: {str(exc).splitlines()[0]}; expected {spec.accepted()}{hint}'
            raise ParamsError(msg) from None
        value = plain(node.get_parameter(spec.name).value)
        values[spec.name] = [] if value is None and spec.kind is list else value  # `name: []` is "not set"
    # rclpy keeps an override (params file, -p) for a name nobody declares and says nothing: a
    # typo would run on the default. rclpy's own parameters (use_sim_time, ...) are declared.
    for name in sorted(overrides):
        if not node.has_parameter(name) and not name.startswith('qos_overrides.'):
            raise ParamsError(unknown_parameter(f'{node.get_name()} (params file or -p)', name, values))
    return values


def _number(value: object) -> float | None:
    """``value`` as a float if it is a number or a string that reads as one, else None; an
    integer only if the float is exactly it (not 2**53 + 1)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return exact_float(value)
    if isinstance(value, float):
        return value
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def as_declared(spec: ParamSpec, parameter: Parameter) -> Parameter:
    """``parameter`` in the type its row declares, where the CLI's typing got it wrong (a live set,
    and at start-up a params file's or ``-p``'s value).

    ``ros2 param set NODE x 1e-06`` and ``ros2 param load`` of a ``ros2 param dump`` type a value
    by reading its text as YAML 1.1, where ``1e-06`` (no decimal point) is a string, ``1`` an
    integer and ``[0, 86.9]`` a string: a float row takes an integer or a string that reads as
    a number, a list row an integer array, an empty array of any type, or a string that reads
    as a list of numbers. Anything else is left for rclpy to refuse by its type.
    """
    value = parameter.value
    if spec.kind is float and parameter.type_ in (Parameter.Type.INTEGER, Parameter.Type.STRING):
        number = _number(value)
        if number is not None:
            return Parameter(parameter.name, Parameter.Type.DOUBLE, number)
    if spec.kind is list and parameter.type_ is not Parameter.Type.DOUBLE_ARRAY:
        try:
            items = yaml.safe_load(value) if isinstance(value, str) else value
        except yaml.YAMLError:
            return parameter
        if isinstance(items, list | tuple | array.array) and not isinstance(items, str | bytes):
            numbers = [_number(item) for item in items]
            if all(n is not None for n in numbers):
                return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY, numbers)
    return parameter


def start_up_only(node: Node, parameter: Parameter) -> str:
    """Why a live change of ``use_sim_time`` is refused ('' when it changes nothing).

    The time base decides the safety watch (stale force in wall or sim time) and how the
    samples are read; switching it under a running loop silently disabled the watch.
    """
    current = node.get_parameter('use_sim_time').value
    if parameter.value == current:
        return ''
    return (
        f'use_sim_time is chosen at start-up, not while the node runs (it is {current!r}): '
        f'restart {node.get_name()} with -p use_sim_time:={str(parameter.value).lower()}'
    )


class ParameterGuard:
    """Vets every parameter change against the table and a cross-field check, atomically.

    ``build(values)`` must raise ForceControlError (or a subclass) with a reason for an invalid set
    and return the node's new configuration otherwise; ``apply(config, changed)`` receives it
    after rclpy has committed a change of at least one value (logged with the new values).
    """

    def __init__(
        self,
        node: Node,
        table: Iterable[ParamSpec],
        values: Mapping[str, ParamValue],
        build: Callable[[Mapping[str, object]], Any],
        apply: Callable[[Any, set[str]], None],
        errors: tuple[type[Exception], ...] = (ForceControlError,),
    ) -> None:
        self._specs = {spec.name: spec for spec in table}
        self._values = dict(values)
        self._build = build
        self._apply = apply
        self._errors = errors
        self._pending: tuple[Any, set[str], dict[str, ParamValue]] | None = None
        self._node = node
        node.add_pre_set_parameters_callback(self._as_declared)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    @property
    def values(self) -> dict[str, ParamValue]:
        return dict(self._values)

    def _as_declared(self, parameters: list[Parameter]) -> list[Parameter]:
        return [as_declared(self._specs[p.name], p) if p.name in self._specs else p for p in parameters]

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        candidate = dict(self._values)
        changed: set[str] = set()
        for parameter in parameters:
            spec = self._specs.get(parameter.name)
            if parameter.name == 'use_sim_time':
                reason = start_up_only(self._node, parameter)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            if spec is None:
                continue  # rclpy's own parameters (use_sim_time, qos overrides) are not ours to vet
            try:
                candidate[parameter.name] = spec.check(plain(parameter.value))
            except self._errors as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if candidate[parameter.name] != self._values.get(parameter.name):
                changed.add(parameter.name)
        try:
            config = self._build(candidate)
        except self._errors as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (config, changed, candidate)
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[Parameter]) -> None:
        if self._pending is None:
            return
        config, changed, candidate = self._pending
        self._pending = None
        self._values = candidate
        if not changed:
            return  # the values it already had: nothing to apply or to say
        self._node.get_logger().info(
            'parameters changed: ' + ', '.join(f'{name} = {candidate[name]!r}' for name in sorted(changed))
        )
        self._apply(config, changed)

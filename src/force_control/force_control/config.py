"""A parameter set of outer_force_controller as the controller core's ControllerConfig.

The values are validated against force_control.params.CONTROLLER_PARAMS and cross-checked (a
k_f the PI servo cannot be stable with, a retract speed above the velocity limit, a non-unit
axis); each refusal is a ParamsError naming the value and what is accepted.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from force_control.core.command import CommandParams, unit_axis
from force_control.core.controller import ControllerConfig
from force_control.core.laws import LawParams
from force_control.core.reference import ReferenceParams
from force_control.core.safety import SafetyLimits
from force_control.core.servo import pi_force_gain_limit
from force_control.core.topic_reference import TopicReferenceParams
from force_control.errors import ForceControlError, ParamsError
from force_control.params import CONTROLLER_PARAMS, NODE_NAME, TOPIC_REFERENCE
from force_control.paramspec import Values, load, validate


def controller_config(values: Mapping[str, object]) -> ControllerConfig:
    """Build the law and reference from a parameter set (validated, cross-checked)."""
    v = Values(validate(CONTROLLER_PARAMS, values, f'{NODE_NAME} parameters'))
    try:
        law = LawParams(
            controller=v.text('controller'),
            k_f=v.number('k_f'),
            alpha=v.number('alpha'),
            gamma=v.number('gamma'),
            gamma_hat_initial=v.number('gamma_hat_initial'),
            gamma_min=v.number('gamma_min'),
            gamma_max=v.number('gamma_max'),
            contact_threshold_n=v.number('contact_threshold_n'),
            contact_hysteresis_n=v.number('contact_hysteresis_n'),
            excitation_threshold_n_per_s=v.number('excitation_threshold_n_per_s'),
            blend_time_s=v.number('blend_time_s'),
            velocity_limit_m_per_s=v.number('velocity_limit_m_per_s'),
            adapt_max_interval_s=v.number('sensor_timeout_ms') / 1000.0,
        )
        use_topic = v.text('reference.type') == TOPIC_REFERENCE
        reference = ReferenceParams(
            type='constant' if use_topic else v.text('reference.type'),
            offset_n=v.number('reference.offset_n'),
            amplitude_n=v.number('reference.amplitude_n'),
            frequency_hz=v.number('reference.frequency_hz'),
            frequency_end_hz=v.number('reference.frequency_end_hz'),
            start_time_s=v.number('reference.start_time_s'),
            duration_s=v.number('reference.duration_s'),
            components=v.integer('reference.components'),
            seed=v.integer('reference.seed'),
        )
    except ForceControlError as exc:
        msg = f'{NODE_NAME} parameters: {exc}'
        raise ParamsError(msg) from None
    check_force_gain(v, law)
    if v.number('retract_speed_m_per_s') > law.velocity_limit_m_per_s:
        msg = (
            f'retract_speed_m_per_s = {v.number("retract_speed_m_per_s")!r} is above velocity_limit_m_per_s = '
            f'{law.velocity_limit_m_per_s!r}; accepted: retract_speed_m_per_s in (0, velocity_limit_m_per_s]'
        )
        raise ParamsError(msg)
    limits = SafetyLimits(
        force_limit_n=v.number('force_limit_n'),
        sensor_range_n=v.number('sensor_range_n'),
        sensor_timeout_ns=round(v.number('sensor_timeout_ms') * 1e6),
        retract_speed_m_per_s=v.number('retract_speed_m_per_s'),
        retract_timeout_ns=round(v.number('retract_timeout_s') * 1e9),
        tare_samples=v.integer('tare_samples'),
    )
    try:
        force_axis = unit_axis('force_axis', v.numbers('force_axis'))
        command = CommandParams(
            interface=v.text('command_interface'),
            press_direction=v.integer('press_direction'),
            max_lead_m=v.number('position.max_lead_m'),
            twist_axis=unit_axis('twist.axis', v.numbers('twist.axis')),
            twist_frame_id=v.text('twist.frame_id'),
        )
    except ForceControlError as exc:
        msg = f'{NODE_NAME} parameters: {exc}'
        raise ParamsError(msg) from None
    return ControllerConfig(
        law=law,
        reference=reference,
        feedforward=v.text('feedforward'),
        limits=limits,
        period_s=1.0 / v.number('sample_rate_hz'),
        command=command,
        use_topic=use_topic,
        topic=TopicReferenceParams(
            rate_time_constant_s=v.number('reference.rate_time_constant_s'),
            timeout_ns=round(v.number('reference.topic_timeout_s') * 1e9),
            initial_n=v.number('reference.offset_n'),
        ),
        force_axis=force_axis,
    )


def check_force_gain(v: Values, law: LawParams) -> None:
    """Refuse a k_f the configured PI servo cannot be stable with (Routh-Hurwitz).

    The stiffness assumed is the known compliance's, k = 1/gamma; a stiffer environment
    lowers the limit.
    """
    if v.text('servo.inner_loop') != 'pi' or law.gamma <= 0:
        return
    missing = [name for name in ('servo.mass_kg', 'servo.k_v_ns_per_m') if not v.number(name) > 0]
    if missing:
        msg = (
            f"servo.inner_loop = 'pi' checks k_f against the PI servo's stability limit, which needs "
            f'{" and ".join(missing)} (0: not given); accepted: each > 0, or servo.inner_loop unknown (no check)'
        )
        raise ParamsError(msg)
    limit = pi_force_gain_limit(
        v.number('servo.mass_kg'),
        v.number('servo.k_v_ns_per_m'),
        v.number('servo.k_i_n_per_m'),
        1.0 / law.gamma,
        v.flag('servo.backdrivable'),
    )
    if law.k_f >= limit:
        msg = (
            f'k_f = {law.k_f!r} is at or above {limit:.6g}, the stability limit of the PI servo '
            f'(servo.* parameters) on an environment of k = 1/gamma = {1.0 / law.gamma:.6g} N/m; '
            f'accepted: k_f in (0, {limit:.6g})'
        )
        raise ParamsError(msg)


def load_controller(paths: Iterable[Path] = (), overrides: Mapping[str, object] | None = None) -> ControllerConfig:
    """Controller config from defaults, params files (in order) and explicit overrides."""
    values: dict[str, object] = dict(load(CONTROLLER_PARAMS, NODE_NAME, paths))
    values.update(overrides or {})
    return controller_config(values)

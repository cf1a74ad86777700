"""A parameter set of outer_force_controller as the controller core's ControllerConfig.

``CONTROLLER`` is the table: the rows of force_control.params build the ControllerConfig
generically (force_control.paramspec.Table), and then the cross-parameter checks below run
(a k_f the PI servo cannot be stable with, a k_f the sampled loop diverges with on a surface
the configuration admits, a retract speed above the velocity limit, the estimate's bounds, ...);
each refusal is a ParamsError naming the value and what is accepted. What is accepted but
likely wrong (a loop gain above 1, TTC with nothing to feed forward) is ``config_warnings``,
which the node logs at start and on a change. ``DEFAULTS`` is the configuration of the rows'
defaults, where code that needs a variant starts.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from force_control.core.command import JOINT_INTERFACES
from force_control.core.controller import ControllerConfig
from force_control.core.laws import LOOP_GAIN_DIVERGES, LOOP_GAIN_RINGS, loop_gain
from force_control.core.servo import pi_force_gain_limit
from force_control.errors import ParamsError
from force_control.params import CONTROLLER_PARAMS, NODE_NAME
from force_control.paramspec import Table, Values


def _refuse(message: str) -> None:
    msg = f'{NODE_NAME} parameters: {message}'
    raise ParamsError(msg)


def check_law(config: ControllerConfig, _: Values) -> None:
    """The law's parameters that depend on each other: the estimate's bounds, the contact's hysteresis."""
    law = config.law
    if law.gamma_max < law.gamma_min:
        _refuse(f'gamma_max = {law.gamma_max!r} must be finite and >= gamma_min = {law.gamma_min!r}')
    if not law.gamma_min <= law.gamma_hat_initial <= law.gamma_max:
        _refuse(
            f'gamma_hat_initial = {law.gamma_hat_initial!r} must lie in '
            f'[gamma_min, gamma_max] = [{law.gamma_min!r}, {law.gamma_max!r}]'
        )
    if law.contact_hysteresis_n > law.contact_threshold_n:
        _refuse(
            f'contact_hysteresis_n = {law.contact_hysteresis_n!r} must not exceed '
            f'contact_threshold_n = {law.contact_threshold_n!r}'
        )


def check_reference(config: ControllerConfig, _: Values) -> None:
    """A multisine's frequencies are log-spaced: neither may be 0."""
    reference = config.reference
    if reference.type == 'multisine':
        for name in ('frequency_hz', 'frequency_end_hz'):
            value = getattr(reference, name)
            if not value > 0:
                _refuse(f'reference.{name} = {value!r} must be a finite number in (0, inf] for a multisine')


def check_command(config: ControllerConfig, v: Values) -> None:
    """The press direction is a sign; the joint interfaces' chain ends at a named sensor frame."""
    if config.command.press_direction not in (1, -1):
        _refuse(f'press_direction = {config.command.press_direction!r}; accepted: 1 or -1')
    command = config.command
    if command.twist_follows and command.interface != 'twist':
        _refuse(
            f'twist.follow_targets = true is for the twist interface, not command_interface = '
            f'{command.interface!r} (the joint interfaces follow targets anyway); accepted: false'
        )
    if command.kinematic and not v.text('sensor_frame_id'):
        needs = 'twist.follow_targets = true' if command.twist_follows else f'command_interface = {command.interface!r}'
        _refuse(
            f"{needs} needs sensor_frame_id, the sensor's frame in the "
            "arm's URDF (the force axis turns with it); accepted: a frame name, not ''"
        )
    frames = (config.arm.base_frame, v.text('sensor_frame_id'))
    if command.twist_follows and command.twist_frame_id not in frames:
        _refuse(
            f'twist.follow_targets = true sends the twist in arm.base_frame or sensor_frame_id, not twist.frame_id = '
            f'{command.twist_frame_id!r}; accepted: {frames[0]!r} or {frames[1]!r}'
        )
    if config.normal.tracking and not command.kinematic:
        _refuse(
            f"normal.tracking = true needs the arm's kinematics: command_interface = "
            f'{command.interface!r}; accepted: one of {", ".join(JOINT_INTERFACES)}, twist with '
            'twist.follow_targets true, or normal.tracking false'
        )


def check_retract_speed(config: ControllerConfig, _: Values) -> None:
    """The retraction moves no faster than the law may."""
    speed, limit = config.limits.retract_speed_m_per_s, config.law.velocity_limit_m_per_s
    if speed > limit:
        msg = (
            f'retract_speed_m_per_s = {speed!r} is above velocity_limit_m_per_s = '
            f'{limit!r}; accepted: retract_speed_m_per_s in (0, velocity_limit_m_per_s]'
        )
        raise ParamsError(msg)


def check_stale_resume(config: ControllerConfig, v: Values) -> None:
    """A ride-through shorter than the timeout would never be used: a gap that short latches no stop."""
    limits = config.limits
    if 0 < limits.stale_resume_ns <= limits.sensor_timeout_ns:
        _refuse(
            f'stale_resume_ms = {v.number("stale_resume_ms")!r} is not above sensor_timeout_ms = '
            f'{v.number("sensor_timeout_ms")!r}, so no stale stop could ride through; accepted: 0 (off) '
            'or stale_resume_ms > sensor_timeout_ms'
        )


def check_force_gain(config: ControllerConfig, v: Values) -> None:
    """Refuse a k_f the configured PI servo cannot be stable with (Routh-Hurwitz).

    The stiffness assumed is the known compliance's, k = 1/gamma; a stiffer environment
    lowers the limit. The check needs the servo's figures and gamma: a PI loop without them is
    refused, not left unchecked.
    """
    law = config.law
    if v.text('servo.inner_loop') != 'pi':
        return
    missing = [name for name in ('servo.mass_kg', 'servo.k_v_ns_per_m', 'gamma') if not v.number(name) > 0]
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


# Rounding at the gain thresholds: gamma_min = k_f T exactly (deadbeat on the stiffest surface
# admitted, as the arm's params files choose) must not read as a gain above 1.
_GAIN_SLACK = 1e-9
TTC_WITHOUT_GAMMA = 'TTC with gamma = 0 feeds nothing forward: it is SPR; set gamma, or use ttca'


def surfaces_met(config: ControllerConfig) -> list[tuple[str, float]]:
    """The compliances (m/N) the configuration says the loop may meet, each with the parameter
    that says so: ``gamma`` when it is given (any law: the feedback term is the same), and for
    TTCA the stiffest surface its projection admits, ``gamma_min``."""
    law = config.law
    met = [('gamma', law.gamma)] if law.gamma > 0 else []
    if law.controller == 'ttca':
        met.append(('gamma_min', law.gamma_min))
    return met


def _loop_gain_said(config: ControllerConfig, name: str, compliance: float) -> tuple[float, str]:
    """The loop gain on one surface of :func:`surfaces_met`, and the sentence that names its numbers."""
    k_f, period = config.law.k_f, config.period_s
    gain = loop_gain(k_f, period, compliance)
    if name == 'gamma_min':
        where = f"with controller = 'ttca', whose estimate admits surfaces down to gamma_min = {compliance!r} m/N"
    else:
        where = f'on the surface of gamma = {compliance!r} m/N'
    said = (
        f'k_f = {k_f!r} {where}, sampled every T = {period:.6g} s (sample_rate_hz = {1.0 / period:.6g}), '
        f'is a loop gain k_f T / {name} = {gain:.6g}'
    )
    return gain, said


def check_loop_gain(config: ControllerConfig, _: Values) -> None:
    """Refuse a k_f the sampled force loop cannot be stable with on a surface the configuration
    admits: with exact tracking df[n+1] = (1 - k_f T / gamma) df[n], which decays only for a
    gain below 2 (force_control.core.laws.loop_gain). A lag of the servo lowers that limit; this
    is the bound no servo can raise."""
    k_f, period = config.law.k_f, config.period_s
    for name, compliance in surfaces_met(config):
        gain, said = _loop_gain_said(config, name, compliance)
        if gain < LOOP_GAIN_DIVERGES * (1.0 - _GAIN_SLACK):
            continue
        if compliance <= 0:
            accepted = f'gamma_min > k_f T / 2 = {k_f * period / 2:.6g} (no k_f is stable on a rigid surface)'
        else:
            accepted = f'k_f < {LOOP_GAIN_DIVERGES * compliance / period:.6g}'
            if name == 'gamma_min':
                accepted += f', or gamma_min > k_f T / 2 = {k_f * period / 2:.6g}'
            accepted += f' (k_f <= {compliance / period:.6g} keeps the error from changing sign every sample)'
        _refuse(
            f'{said}: at {LOOP_GAIN_DIVERGES:g} or more the sampled force loop diverges (its error does not '
            f'decay from one sample to the next); accepted: {accepted}'
        )


def config_warnings(config: ControllerConfig) -> tuple[str, ...]:
    """What a configuration that passes every check may still get wrong, in words: a loop gain
    between 1 and 2 on a surface it admits (stable, but the error changes sign every sample, a
    ring at half the sample rate that any lag of the servo makes worse), and TTC with gamma = 0."""
    warnings = []
    for name, compliance in surfaces_met(config):
        gain, said = _loop_gain_said(config, name, compliance)
        if gain > LOOP_GAIN_RINGS * (1.0 + _GAIN_SLACK):
            warnings.append(
                f'{said}, above {LOOP_GAIN_RINGS:g}: the force error decays but changes sign every sample '
                f'(a ring at {0.5 / config.period_s:.6g} Hz, half the sample rate), and any lag of the servo '
                f'makes it worse; k_f <= {compliance / config.period_s:.6g} keeps the gain at or below 1'
            )
    if config.law.controller == 'ttc' and config.law.gamma == 0:
        warnings.append(TTC_WITHOUT_GAMMA)
    return tuple(warnings)


def resting_bound_text(config: ControllerConfig, bound: int) -> str:
    """What TTCA's estimate resting at a projection bound (force_control.core.laws.ForceLaw.resting_bound:
    -1 gamma_min, +1 gamma_max) says of the environment, and what to change."""
    law = config.law
    if bound < 0:
        return (
            f"TTCA's estimate rests at gamma_min = {law.gamma_min:.6g} m/N: the environment is stiffer than "
            'gamma_min admits (the law meets less compliance than that); lower gamma_min to what the arm '
            'meets, and k_f with it if need be: k_f T / gamma_min at most 1 '
            f'(k_f T = {law.k_f * config.period_s:.6g} m/N)'
        )
    return (
        f"TTCA's estimate rests at gamma_max = {law.gamma_max:.6g} m/N: the environment is softer than "
        'gamma_max admits (the law meets more compliance than that); raise gamma_max'
    )


CONTROLLER: Table[ControllerConfig] = Table(
    NODE_NAME,
    CONTROLLER_PARAMS,
    ControllerConfig,
    (
        check_law,
        check_reference,
        check_command,
        check_force_gain,
        check_loop_gain,
        check_retract_speed,
        check_stale_resume,
    ),
)
DEFAULTS = CONTROLLER.defaults()


def controller_config(values: Mapping[str, object]) -> ControllerConfig:
    """Build the law and reference from a parameter set (validated, cross-checked)."""
    return CONTROLLER.build(values)


def load_controller(paths: Iterable[Path] = (), overrides: Mapping[str, object] | None = None) -> ControllerConfig:
    """Controller config from defaults, params files (in order) and explicit overrides."""
    return CONTROLLER.load(paths, overrides)

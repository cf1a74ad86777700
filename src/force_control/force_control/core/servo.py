"""What the controller must know of the inner velocity servo it drives: its stability limit.

Pure maths, no ROS: the controller refuses a force gain its configured PI servo cannot be
stable with (force_control.config.check_force_gain), and the bench's tests check the limit
against the simulated plant.
"""

from __future__ import annotations

import math


def pi_force_gain_limit(
    mass_kg: float,
    k_v_ns_per_m: float,
    k_i_n_per_m: float,
    stiffness_n_per_m: float,
    backdrivable: bool = True,
) -> float:
    """Largest stable outer force gain k_f (m/(N s)) around a PI velocity loop (inf if none).

    Contact plus the PI servo and the integral force loop give the characteristic polynomial
    ``m s^3 + k_v s^2 + (k_v k k_f + k_i + k_b) s + k_i k k_f`` (k_b = k if backdrivable, else 0),
    continuous time, friction and saturation neglected. Routh-Hurwitz: stable iff
    ``k_v (k_v k k_f + k_i + k_b) > m k_i k k_f``, i.e. k_f below
    ``k_v (k_i + k_b) / (k (m k_i - k_v^2))`` when m k_i > k_v^2; otherwise stable for all k_f.
    """
    k_b = stiffness_n_per_m if backdrivable else 0.0
    excess = mass_kg * k_i_n_per_m - k_v_ns_per_m**2
    if stiffness_n_per_m <= 0 or excess <= 0:
        return math.inf
    return k_v_ns_per_m * (k_i_n_per_m + k_b) / (stiffness_n_per_m * excess)

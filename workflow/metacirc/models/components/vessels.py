"""Vessel blocks: linear and quadratic resistances, compliances, a distensible resistance.

Conventions (those of every model here: pressures in mmHg, volumes in mL, flows in mL/s,
resistances in mmHg·s/mL, compliances in mL/mmHg): a compliant vessel stores a volume
``V`` (mL) and has pressure ``P = (V − V_unstressed) / C``; a resistance carries the flow
``Q`` (mL/s) from its upstream to its downstream node. Every function acts on one sample
and is ``numba.njit``.
"""

from __future__ import annotations

import math

from metacirc.models.jit import numba

#: 1 mmHg in dyn/cm² (CGS pressure).
MMHG_IN_DYN_CM2 = 1333.22


@numba.njit(cache=True)
def resistance_flow(p_up_mmhg: float, p_down_mmhg: float, resistance: float) -> float:
    """Flow (mL/s) through a linear resistance (mmHg·s/mL): Q = ΔP / R."""
    return (p_up_mmhg - p_down_mmhg) / resistance


@numba.njit(cache=True)
def quadratic_resistance_flow(
    p_up_mmhg: float, p_down_mmhg: float, resistance: float, loss: float
) -> float:
    """Flow (mL/s) through ΔP = R·Q + K·Q|Q|, solved for Q in closed form.

    ``resistance`` R in mmHg·s/mL, ``loss`` K in mmHg·s²/mL² (K = 0 gives the linear
    law). The root Q = sign(ΔP)·2|ΔP| / (R + √(R² + 4K|ΔP|)) is the rationalised form of
    (−R + √(R² + 4K|ΔP|)) / (2K): the same value, without cancellation when K·|ΔP| ≪ R².
    """
    dp = p_up_mmhg - p_down_mmhg
    root = math.sqrt(resistance * resistance + 4.0 * loss * abs(dp))
    magnitude = 2.0 * abs(dp) / (resistance + root)
    return magnitude if dp >= 0.0 else -magnitude


@numba.njit(cache=True)
def compliance_pressure(volume_ml: float, compliance: float, unstressed_ml: float) -> float:
    """Pressure (mmHg) of a compliant vessel: P = (V − V_unstressed) / C, C in mL/mmHg."""
    return (volume_ml - unstressed_ml) / compliance


@numba.njit(cache=True)
def distensible_resistance(
    p_mmhg: float, resistance_ref: float, p_ref_mmhg: float, volume_ref_ml: float,
    compliance: float,
) -> float:
    """Resistance (mmHg·s/mL) of a distensible tube at transmural pressure ``p_mmhg``.

    Poiseuille at constant length gives R ∝ 1/r⁴ ∝ 1/V², so R = R_ref·(V_ref/V)² with the
    tube volume V = V_ref + C·(P − P_ref). ``resistance_ref`` holds at ``p_ref_mmhg``. The
    volume is kept at or above 1 % of ``volume_ref_ml`` so that a collapsing tube stays
    finite (its resistance is then 10⁴·R_ref).
    """
    volume = max(volume_ref_ml + compliance * (p_mmhg - p_ref_mmhg), 0.01 * volume_ref_ml)
    ratio = volume_ref_ml / volume
    return resistance_ref * ratio * ratio


@numba.njit(cache=True, inline="always")
def distensible_conductance(
    p_mmhg: float, conductance_ref: float, p_ref_mmhg: float, volume_ref_ml: float,
    compliance: float,
) -> float:
    """Conductance (mL/s/mmHg) of the distensible tube of :func:`distensible_resistance`.

    G = G_ref·(V/V_ref)², V = V_ref + C·(P − P_ref) kept at or above 1 % of V_ref:
    the reciprocal of :func:`distensible_resistance` (equal to round-off), without a
    division or a branch, so that a right-hand side can use it on every step. With
    ``compliance`` 0 it is exactly ``conductance_ref``.
    """
    volume = volume_ref_ml + compliance * (p_mmhg - p_ref_mmhg)
    floor = 0.01 * volume_ref_ml
    ratio = (volume if volume > floor else floor) / volume_ref_ml
    return conductance_ref * ratio * ratio

"""Time-varying elastance chamber and its raised-cosine activation.

A chamber of volume ``V`` (mL) has pressure p = (E_B + E_A·e(t))·(V − V0) (mmHg), with
passive elastance E_B and active elastance E_A (mmHg/mL). The activation e(t) ∈ [0, 1]
rises as ½(1 − cos(πτ/T_C)) over the contraction time T_C after the onset t_C, falls as
½(1 + cos(πτ'/T_R)) over the relaxation time T_R, and is 0 otherwise; times are taken
modulo the heart period T = 60/HR (s), so a relaxation may wrap into the next beat.
Default parameters (Regazzoni) live in the model files, e.g. ``config/models/liver.yaml``.
"""

from __future__ import annotations

import math

from metacirc.models.jit import numba


@numba.njit(cache=True)
def activation(
    t_s: float, period_s: float, onset_s: float, contraction_s: float, relaxation_s: float
) -> float:
    """Raised-cosine activation e(t) ∈ [0, 1] of a chamber at time ``t_s`` (s).

    Contraction over ``contraction_s`` from ``onset_s``, relaxation over ``relaxation_s``
    right after; all times in s, phase taken modulo ``period_s``. Requires
    contraction_s + relaxation_s ≤ period_s.
    """
    shifted = t_s - onset_s
    tau = shifted - period_s * math.floor(shifted / period_s)
    if tau < contraction_s:
        return 0.5 * (1.0 - math.cos(math.pi * tau / contraction_s))
    tau -= contraction_s
    if tau < relaxation_s:
        return 0.5 * (1.0 + math.cos(math.pi * tau / relaxation_s))
    return 0.0


@numba.njit(cache=True)
def chamber_pressure(
    volume_ml: float, e_active: float, e_passive: float, act: float, v0_ml: float
) -> float:
    """Pressure (mmHg) of an elastance chamber: (E_B + E_A·e)·(V − V0)."""
    return (e_passive + e_active * act) * (volume_ml - v0_ml)

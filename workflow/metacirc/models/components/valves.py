"""Smooth diode valve (Regazzoni et al. 2022, as in the cardioemulator package).

The valve is a resistance switched between ``r_min`` (open) and ``r_max`` (closed) on a
log scale by a steep arctan of the pressure difference ΔP = p_up − p_down (mmHg):

    H(x) = 1/2 + arctan(π/2 · steepness · x)/π,        x = p_down − p_up
    R = 10^(log10 r_min + (log10 r_max − log10 r_min) · H(x)),        Q = ΔP / R

so the valve conducts forward flow with ``r_min`` once ΔP exceeds a few 1/steepness and
leaks negligibly (``r_max``) under back pressure. It is smooth, so explicit and stiff
integrators both behave. Defaults: r_min 0.0075, r_max 75006.2 mmHg·s/mL, steepness
200 /mmHg.
"""

from __future__ import annotations

import math

import numba

#: Open-valve resistance, mmHg·s/mL.
VALVE_R_MIN = 0.0075
#: Closed-valve resistance, mmHg·s/mL.
VALVE_R_MAX = 75006.2
#: Switching steepness of the arctan, 1/mmHg.
VALVE_STEEPNESS = 200.0

_LN10 = math.log(10.0)


@numba.njit(cache=True)
def valve_flow(
    p_up_mmhg: float, p_down_mmhg: float, log10_r_min: float, log10_r_max: float,
    steepness: float,
) -> float:
    """Flow (mL/s) through a smooth diode valve from ``p_up_mmhg`` to ``p_down_mmhg``.

    Takes log10 of the open and closed resistances (mmHg·s/mL), so that a model computes
    them once; ``steepness`` in 1/mmHg.
    """
    dp = p_up_mmhg - p_down_mmhg
    switch = 0.5 - math.atan(0.5 * math.pi * steepness * dp) / math.pi
    log10_r = log10_r_min + (log10_r_max - log10_r_min) * switch
    return dp * math.exp(-_LN10 * log10_r)

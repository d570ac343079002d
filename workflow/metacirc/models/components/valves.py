"""Smooth diode valve (Regazzoni et al. 2022, as in the cardioemulator package).

The valve is a resistance switched between ``r_min`` (open) and ``r_max`` (closed) on a
log scale by a steep arctan of the pressure difference ΔP = p_up − p_down (mmHg):

    H(x) = 1/2 + arctan(π/2 · steepness · x)/π,        x = p_down − p_up
    R = 10^(log10 r_min + (log10 r_max − log10 r_min) · H(x)),        Q = ΔP / R

so the valve conducts forward flow with ``r_min`` once ΔP exceeds a few 1/steepness and
leaks negligibly (``r_max``) under back pressure. It is smooth, so explicit and stiff
integrators both behave. Defaults: r_min 0.0075, r_max 75006.2 mmHg·s/mL, steepness
200 /mmHg.

:func:`valve_flow` evaluates the law as written. :func:`valve_flow_from_constants` is the
same law to round-off for a right-hand side evaluated millions of times: its constants
computed once (:func:`valve_constants`, kept in a model's parameter row), and away from the
switch a power series in place of the arctangent and the exponential.
"""

from __future__ import annotations

import math

import numpy as np

from metacirc.models.jit import numba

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


#: Degree of the series that :func:`valve_flow_from_constants` uses away from the switch
#: (it and :func:`valve_constants_at` unpack exactly ``VALVE_N_CONSTANTS`` values).
VALVE_SERIES_DEGREE = 10
#: Length of the constants vector of :func:`valve_constants`.
VALVE_N_CONSTANTS = 6 + VALVE_SERIES_DEGREE + 1
#: Largest relative truncation error allowed of the series (a few units of round-off).
_SERIES_TOLERANCE = 1e-16


def valve_constants(log10_r_min: float, log10_r_max: float, steepness: float) -> np.ndarray:
    """Constants (``VALVE_N_CONSTANTS``,) of the smooth diode for :func:`valve_flow_from_constants`.

    The valve law of :func:`valve_flow`, Q = ΔP·10^(−log10 R), rewritten with
    x = π/2·steepness·ΔP and a = ln10·(log10 r_max − log10 r_min)/π as
    Q = ΔP·exp(a·atan x)/√(r_min·r_max). Away from the switch (|x| ≥ x_s, ΔP of a fraction
    of a mmHg, about 99 % of a beat's evaluations) atan x = ±π/2 − atan(1/x), so
    Q = ΔP·f(1/x)/r_min when open and ΔP·f(1/x)/r_max when closed, with
    f(u) = exp(−a·atan u) a power series Σ c_n u^n whose coefficients follow from
    (1 + u²) f′ = −a f: c_0 = 1, c_1 = −a, c_{n+1} = (−a c_n − (n − 1) c_{n−1})/(n + 1).
    x_s is the smallest power of two at which the series of degree
    ``VALVE_SERIES_DEGREE`` is exact to 1e-16 relative, so that the two forms agree to
    round-off.

    Layout: gain π/2·steepness (1/mmHg), x_s (1), 1/r_min, 1/r_max, 1/√(r_min·r_max)
    (mL/s/mmHg), a (1), then c_0 … c_degree. Resistances in mmHg·s/mL, as log10;
    ``steepness`` in 1/mmHg.
    """
    a = _LN10 * (log10_r_max - log10_r_min) / math.pi
    n_terms = 60
    coefficients = np.zeros(n_terms)
    coefficients[0], coefficients[1] = 1.0, -a
    for n in range(1, n_terms - 1):
        coefficients[n + 1] = (-a * coefficients[n] - (n - 1) * coefficients[n - 1]) / (n + 1)
    degree = VALVE_SERIES_DEGREE
    powers = np.arange(n_terms)
    switch = math.inf
    for exponent in range(2, 20):
        u = 2.0 ** -exponent
        tail = np.sum(np.abs(coefficients[degree + 1:]) * u ** powers[degree + 1:])
        head = 1.0 - np.sum(np.abs(coefficients[1:degree + 1]) * u ** powers[1:degree + 1])
        if head > 0.0 and tail <= _SERIES_TOLERANCE * head:
            switch = 2.0 ** exponent
            break
    return np.concatenate((
        [0.5 * math.pi * steepness, switch, 10.0 ** -log10_r_min, 10.0 ** -log10_r_max,
         10.0 ** (-0.5 * (log10_r_min + log10_r_max)), a],
        coefficients[:degree + 1],
    ))


@numba.njit(cache=True, inline="always")
def valve_constants_at(row: np.ndarray, base: int) -> tuple[float, ...]:
    """The valve constants stored at ``row[base : base + VALVE_N_CONSTANTS]``, as a tuple.

    A model keeps the constants of :func:`valve_constants` in its parameter row and reads
    them once per right-hand side with this; a tuple (not an array) is what
    :func:`valve_flow_from_constants` takes, so that inlining it adds no reference counting.
    """
    return (row[base], row[base + 1], row[base + 2], row[base + 3], row[base + 4],
            row[base + 5], row[base + 6], row[base + 7], row[base + 8], row[base + 9],
            row[base + 10], row[base + 11], row[base + 12], row[base + 13], row[base + 14],
            row[base + 15], row[base + 16])


@numba.njit(cache=True, inline="always")
def valve_flow_from_constants(
    p_up_mmhg: float, p_down_mmhg: float, constants: tuple[float, ...],
) -> float:
    """Flow (mL/s) through the smooth diode valve of :func:`valve_flow`, faster.

    ``constants`` is the tuple of :func:`valve_constants_at` (the values of
    :func:`valve_constants`). Equal to :func:`valve_flow` to round-off (a few 1e-15
    relative): away from the switch a power series (evaluated by Estrin's scheme) replaces
    the arctangent and the exponential, leaving one division; near it, one arctangent and
    one exponential instead of an arctangent and a power of ten.
    """
    (gain, switch, g_open, g_closed, g_mid, exponent,
     c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10) = constants
    dp = p_up_mmhg - p_down_mmhg
    x = gain * dp
    if abs(x) >= switch:
        u = 1.0 / x
        u2 = u * u
        u4 = u2 * u2
        low = (c0 + c1 * u) + (c2 + c3 * u) * u2
        middle = (c4 + c5 * u) + (c6 + c7 * u) * u2
        high = (c8 + c9 * u) + c10 * u2
        series = (low + middle * u4) + high * (u4 * u4)
        flow = dp * (g_open if x > 0.0 else g_closed) * series
    else:
        flow = dp * g_mid * math.exp(exponent * math.atan(x))
    return flow

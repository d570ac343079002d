"""Indicator transport through compartments: propagators, their inversion, a pulsatile organ.

The building blocks of the contrast-agent model (Model 3), each knowing one thing:

- Propagators ``h(t)`` as Laplace transforms ``H(s) = ∫ h(t) e^{-st} dt``, so that a
  convolution ``c_out = h * c_in`` is a product and recirculation by passes is a geometric
  series. The gamma ("chain") propagator of mean transit ``T`` (s) and dispersion ``D``
  (dimensionless; ``D = 1`` a well-mixed compartment, ``D -> 0`` plug flow) is
  ``h(t) = t^{n-1} e^{-t/(TD)} / (Γ(n) (TD)^n)`` with ``n = 1/D``, as in dcmri's
  ``prop_chain``; its transform is ``(1 + sTD)^{-1/D}``.
- A first-order elimination at rate ``α`` (1/s) everywhere in the blood multiplies every
  propagator by ``e^{-αt}``, that is, evaluates its transform at ``s + α``.
- Back to time by a damped FFT (a numerical inverse Laplace transform): the transform is
  sampled on ``s_k = γ + iω_k`` for a period ``L``, inverted by ``irfft`` and undamped by
  ``e^{γt}``. The damping ``γ`` makes the periodic images of the never-ending plateau
  negligible (``e^{-γL}``), so no signal needs to decay within ``L``.
- A well-mixed organ compartment driven by a pulsatile flow, ``V dc/dt = Q(t)(c_in − c)
  − αVc``, integrated exactly step by step in the cumulative-flow variable.

All kernels work on one sample at a time (numba), so a sample's result never depends on
which other samples share its batch.
"""

from __future__ import annotations

import cmath
import math

import numpy as np

from metacirc.models.jit import numba

#: ``γL`` of the damped FFT: the periodic images of a signal are damped by ``e^{-25}``
#: (about 1.4e-11 of the signal one period later).
ALIAS_SUPPRESSION = 25.0


@numba.njit(cache=True)
def chain_transfer(s: complex, mean_transit_s: float, dispersion: float) -> complex:
    """Transform of the gamma (chain) propagator: ``(1 + s T D)^(-1/D)``.

    ``mean_transit_s`` is T (s), ``dispersion`` D (1); D = 0 is plug flow ``e^{-sT}``,
    D = 1 a well-mixed compartment ``1/(1 + sT)`` and T = 0 the identity. ``s`` in 1/s,
    with a positive real part.
    """
    if mean_transit_s == 0.0:
        return 1.0 + 0.0j
    if dispersion == 0.0:
        return cmath.exp(-s * mean_transit_s)
    if dispersion == 1.0:
        return 1.0 / (1.0 + s * mean_transit_s)
    return cmath.exp(-cmath.log(1.0 + s * (mean_transit_s * dispersion)) / dispersion)


@numba.njit(cache=True)
def box_transfer(s: complex, duration_s: float) -> complex:
    """Transform of a unit-area box of ``duration_s`` (s) starting at t = 0.

    ``(1 − e^{-s t_b}) / (s t_b)``; a zero duration is an impulse (transform 1).
    """
    if duration_s == 0.0:
        return 1.0 + 0.0j
    x = s * duration_s
    return -_expm1(-x) / x


@numba.njit(cache=True)
def _expm1(z: complex) -> complex:
    """``e^z − 1`` without cancellation for small ``|z|``."""
    if abs(z) < 1e-5:
        return z * (1.0 + z * (0.5 + z / 6.0))
    return cmath.exp(z) - 1.0


def damped_grid(period_s: float, step_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Times (s), complex frequencies ``s_k`` (1/s) and damping γ (1/s) of a damped FFT.

    The period ``period_s`` must be a whole number of ``step_s``; times are
    ``j·step_s``, ``j = 0 … N−1``, and ``s_k = γ + 2πik/L``, ``k = 0 … N/2``.
    """
    n = round(period_s / step_s)
    if n < 8 or abs(n * step_s - period_s) > 1e-9 * period_s:
        raise ValueError(
            f"transform period {period_s} s must be a whole number (at least 8) of "
            f"transform steps {step_s} s"
        )
    damping = ALIAS_SUPPRESSION / period_s
    times = np.arange(n) * step_s
    omega = 2.0 * np.pi * np.arange(n // 2 + 1) / period_s
    return times, damping + 1j * omega, damping


def invert_damped(
    spectrum: np.ndarray, n_times: int, step_s: float, undamp: np.ndarray
) -> np.ndarray:
    """Time signal from its transform sampled on a :func:`damped_grid`.

    ``spectrum`` is ``F(s_k)`` for one sample (1-D); ``undamp`` is ``e^{γ t_j}``. Returns
    ``f(t_j)`` in the unit of ``F``·(1/s). One sample per call, so that FFT batching can
    never couple samples.
    """
    return np.fft.irfft(spectrum, n=n_times) * (undamp / step_s)


@numba.njit(cache=True)
def catmull_rom(values: np.ndarray, step_s: float, times_s: np.ndarray) -> np.ndarray:
    """Cubic (Catmull–Rom) interpolation of ``values`` given on ``j·step_s`` at ``times_s``.

    Values before the first grid point are taken as 0 (a causal signal); ``times_s`` must
    lie at least two steps before the end of the grid.
    """
    out = np.empty(times_s.size)
    n = values.size
    for i in range(times_s.size):
        x = times_s[i] / step_s
        j = math.floor(x)
        u = x - j
        p0 = values[j - 1] if j >= 1 else 0.0
        p1 = values[j] if j >= 0 else 0.0
        p2 = values[j + 1] if j + 1 < n else values[n - 1]
        p3 = values[j + 2] if j + 2 < n else values[n - 1]
        out[i] = p1 + 0.5 * u * (
            p2 - p0 + u * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + u * (3.0 * (p1 - p2) + p3 - p0))
        )
    return out


@numba.njit(cache=True)
def half_sine_cumulative_flow(
    times_s: np.ndarray,
    mean_flow_ml_s: float,
    period_s: float,
    systolic_fraction: float,
    pulsatility: float,
) -> np.ndarray:
    """Volume (mL) delivered by a pulsatile flow generator from t = 0 to each time.

    The flow is ``Q(t) = Q̄ (1 − p + p g(t))``: ``g`` a half-sine ejection of duration
    ``systolic_fraction·period_s`` at the start of every period, zero in diastole,
    normalised to a mean of 1; ``p = pulsatility`` blends it with a steady flow (p = 1 a
    pure flow generator, p = 0 steady flow). The mean flow is ``mean_flow_ml_s`` for any p.
    """
    out = np.empty(times_s.size)
    systole = systolic_fraction * period_s
    for i in range(times_s.size):
        t = times_s[i]
        cycles = math.floor(t / period_s)
        r = t - cycles * period_s
        if r < systole:
            ejected = 0.5 * period_s * (1.0 - math.cos(math.pi * r / systole))
        else:
            ejected = period_s
        pulsatile = cycles * period_s + ejected
        out[i] = mean_flow_ml_s * ((1.0 - pulsatility) * t + pulsatility * pulsatile)
    return out


@numba.njit(cache=True)
def pulsatile_compartment(
    times_s: np.ndarray,
    inflow_mg_l: np.ndarray,
    cumulative_flow_ml: np.ndarray,
    volume_ml: float,
    elimination_per_s: float,
) -> np.ndarray:
    """Concentration (mg/L) in a well-mixed compartment ``V dc/dt = Q(t)(c_in − c) − αVc``.

    Starts empty at ``times_s[0]``. With ``w = c e^{αt}`` and the flow-time
    ``u = ∫Q dt / V`` the equation is ``dw/du = w_in − w``, solved exactly on each step for
    an inflow linear in ``u``: the step error is that of the linear inflow only, however
    sharp the pulsation (no step limit from the flow; diastole with zero flow is exact).
    """
    n = times_s.size
    out = np.empty(n)
    w = 0.0
    out[0] = 0.0
    a_prev = inflow_mg_l[0] * math.exp(elimination_per_s * times_s[0])
    for i in range(1, n):
        du = (cumulative_flow_ml[i] - cumulative_flow_ml[i - 1]) / volume_ml
        a = inflow_mg_l[i] * math.exp(elimination_per_s * times_s[i])
        if du < 1e-8:
            decay = 1.0 - du
            phi1 = 1.0 - 0.5 * du
        else:
            decay = math.exp(-du)
            phi1 = -math.expm1(-du) / du
        w = a + (w - a_prev) * decay - (a - a_prev) * phi1
        a_prev = a
        out[i] = w * math.exp(-elimination_per_s * times_s[i])
    return out

"""Model 3: an intravenous contrast-agent bolus carried around the body to a perfused organ.

Hemodynamics first (mean flows, then a pulsatile organ flow), transport second:

1. Flows. A flow generator sets the cardiac output ``Q = CO·1000/60`` (mL/s). The organ
   branch has resistance ``R_o = MAP/(x_organ·Q)`` (mmHg·s/mL), so that without a stenosis
   it takes the share ``x_organ`` of Q. The stenosis before the organ (area reduction
   ``s0``) adds ``K_s Q_o²`` with ``K_s = K_t ρ/(2A0²)·(1/(1 − s0) − 1)²`` (Young–Tsai
   form, as svZeroDSolver's stenosis term; CGS divided by 1333.22 for mmHg), and
   ``MAP = R_o Q_o + K_s Q_o²`` is solved in closed form,
   ``Q_o = 2 MAP / (R_o + √(R_o² + 4 K_s MAP))`` (the stable form of the quadratic root).
   The rest of the output, ``Q − Q_o``, perfuses the rest of the body.
2. Volumes and transit times. Blood volume ``V_b = body weight × specific blood volume``.
   Heart–lungs: ``T_hl = f_hl·V_b/Q``. Organ: blood volume ``V_o = k_o·x_organ·V_b``
   (``k_o`` the ratio of its volume share to its flow share), transit ``V_o/Q_o``. The rest
   of the body is two parallel pathways: a fast one (share φ of ``Q − Q_o``) whose mean
   transit is the recirculation time τ (the input), and a slow, well-mixed one that holds
   the remaining volume, ``T_slow = ((V_b − Q T_hl − V_o)/(Q − Q_o) − φτ)/(1 − φ)``.
   This is how τ and ``V_b/Q`` are reconciled: the volume of the whole loop is
   ``Q·(T_hl + mean systemic transit) = V_b`` exactly (central volume principle), so the
   mixed plateau is ``dose/V_b`` whatever τ; τ only sets when the main recirculation peak
   returns. A sample whose τ cannot fit (``T_slow <= 0``) is ``constraint_violated``.
3. Transport. The bolus (``dose_mg`` over ``bolus_duration_s`` from t = 0) enters the venous
   blood, passes heart and lungs (chain propagator) to the arteries; every further pass
   goes through the body (organ ∥ fast ∥ slow) and heart–lungs again. With uniform
   first-order elimination at rate α, a pass along a path of transit t keeps ``e^{-αt}``
   (``e^{-ατ}`` along the main pathway): exactly the transforms evaluated at ``s + α``.
   The sum over passes is either truncated (option ``recirculation_passes``) or summed in
   closed form, ``H_hl/(1 − H_hl H_body)``.
4. The organ. The measured organ concentration obeys ``V_o dc_o/dt = Q_o(t)(c_a − c_o)
   − αV_o c_o`` with a half-sine pulsatile ``Q_o(t)`` at the heart rate (mean ``Q_o``). In
   the return to the veins the organ is counted with its mean flow (it carries at most 10 %
   of Q, and its ripple averages out within a beat).

Outputs: the organ concentration on ``size`` equispaced times of the window (mg/L), its
peak time (s), peak concentration (mg/L) and area under the curve (mg·s/L) over the window,
and the mean organ flow (mL/s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from metacirc.models.base import (
    CONSTRAINT_VIOLATED,
    NON_FINITE,
    OK,
    Model,
    SimulationResult,
    ok_status,
)
from metacirc.models.components.vessels import MMHG_IN_DYN_CM2
from metacirc.models.jit import numba
from metacirc.models.transport import (
    box_transfer,
    catmull_rom,
    chain_transfer,
    damped_grid,
    half_sine_cumulative_flow,
    invert_damped,
    pulsatile_compartment,
)
from metacirc.parameters import ParameterSpace


@dataclass(frozen=True)
class PerfusionSettings:
    """The named options of the perfusion model, checked; units in the names."""

    dose_mg: float
    bolus_duration_s: float
    window_start_s: float
    window_end_s: float
    blood_density_g_cm3: float
    stenosis_reference_area_cm2: float
    stenosis_loss_coefficient: float
    heart_lung_transit_fraction: float
    heart_lung_dispersion: float
    fast_pathway_flow_fraction: float
    fast_pathway_dispersion: float
    slow_pathway_dispersion: float
    organ_volume_to_flow_share: float
    systolic_fraction: float
    organ_flow_pulsatility: float
    recirculation_passes: int | None
    transform_period_s: float
    transform_step_s: float
    organ_max_step_s: float

    @classmethod
    def from_options(cls, settled: dict[str, Any]) -> PerfusionSettings:
        """The model's ``settled`` options (every key present, every value checked:
        :func:`metacirc.models.load_model` settles them), numbers as floats."""
        passes = settled["recirculation_passes"]
        numbers = {name: float(settled[name]) for name in cls.__annotations__
                   if name != "recirculation_passes"}
        return cls(**numbers, recirculation_passes=None if passes is None else int(passes))


@dataclass(frozen=True)
class Circulation:
    """Mean flows (mL/s), volumes (mL) and transit times (s) of a batch, each ``(B,)``."""

    cardiac_output_ml_s: np.ndarray
    organ_flow_ml_s: np.ndarray
    organ_flow_ratio: np.ndarray
    blood_volume_ml: np.ndarray
    organ_volume_ml: np.ndarray
    heart_lung_transit_s: np.ndarray
    organ_transit_s: np.ndarray
    fast_transit_s: np.ndarray
    slow_transit_s: np.ndarray
    organ_share: np.ndarray
    fast_share: np.ndarray
    slow_share: np.ndarray


def stenosis_coefficient(area_reduction: np.ndarray, settings: PerfusionSettings) -> np.ndarray:
    """Quadratic stenosis coefficient ``K_s`` (mmHg·s²/mL²) for area reductions ``s0`` (1)."""
    expansion = 1.0 / (1.0 - area_reduction) - 1.0
    area = settings.stenosis_reference_area_cm2
    return (
        settings.stenosis_loss_coefficient
        * settings.blood_density_g_cm3
        / (2.0 * area * area)
        * expansion
        * expansion
        / MMHG_IN_DYN_CM2
    )


def organ_flow(
    map_mmhg: np.ndarray, resistance_mmhg_s_ml: np.ndarray, stenosis_mmhg_s2_ml2: np.ndarray
) -> np.ndarray:
    """Flow (mL/s) solving ``MAP = R Q + K Q²``: ``Q = 2 MAP/(R + √(R² + 4 K MAP))``.

    The stable root form: exact for ``K = 0`` and free of cancellation for small K.
    """
    return (2.0 * map_mmhg) / (
        resistance_mmhg_s_ml
        + np.sqrt(
            resistance_mmhg_s_ml * resistance_mmhg_s_ml + 4.0 * stenosis_mmhg_s2_ml2 * map_mmhg
        )
    )


def circulation(values: dict[str, np.ndarray], settings: PerfusionSettings) -> Circulation:
    """Flows, volumes and transit times of every sample (arithmetic and ``sqrt`` only, so
    each sample's numbers are exactly rounded and independent of the batch)."""
    q = values["cardiac_output"] * (1000.0 / 60.0)
    x = values["organ_flow_fraction"]
    resistance = values["mean_arterial_pressure"] / (x * q)
    q_o = organ_flow(
        values["mean_arterial_pressure"],
        resistance,
        stenosis_coefficient(values["stenosis_area_reduction"], settings),
    )
    v_b = values["body_weight"] * values["specific_blood_volume"]
    t_hl = settings.heart_lung_transit_fraction * v_b / q
    v_o = settings.organ_volume_to_flow_share * x * v_b
    q_rest = q - q_o
    phi = settings.fast_pathway_flow_fraction
    tau = values["recirculation_time"]
    rest_transit = (v_b - q * t_hl - v_o) / q_rest
    t_slow = (rest_transit - phi * tau) / (1.0 - phi)
    return Circulation(
        cardiac_output_ml_s=q,
        organ_flow_ml_s=q_o,
        organ_flow_ratio=q_o / (x * q),
        blood_volume_ml=v_b,
        organ_volume_ml=v_o,
        heart_lung_transit_s=t_hl,
        organ_transit_s=v_o / q_o,
        fast_transit_s=tau.copy(),
        slow_transit_s=t_slow,
        organ_share=q_o / q,
        fast_share=phi * q_rest / q,
        slow_share=(1.0 - phi) * q_rest / q,
    )


@numba.njit(cache=True, parallel=True)
def _arterial_spectra(
    s: np.ndarray,
    dose_mg: float,
    bolus_s: float,
    passes: int,
    flow_ml_s: np.ndarray,
    alpha_per_s: np.ndarray,
    t_hl: np.ndarray,
    d_hl: float,
    organ_share: np.ndarray,
    t_organ: np.ndarray,
    fast_share: np.ndarray,
    t_fast: np.ndarray,
    d_fast: float,
    slow_share: np.ndarray,
    t_slow: np.ndarray,
    d_slow: float,
) -> np.ndarray:
    """Transform of the arterial concentration (mg/L·s) of every sample on ``s`` (1/s).

    ``passes < 0``: all passes in closed form; otherwise passes 0 … ``passes`` through the
    body after the first heart–lung transit.
    """
    n = flow_ml_s.size
    out = np.empty((n, s.size), dtype=np.complex128)
    for b in numba.prange(n):
        scale = 1000.0 * dose_mg / flow_ml_s[b]
        for k in range(s.size):
            se = s[k] + alpha_per_s[b]
            h_hl = chain_transfer(se, t_hl[b], d_hl)
            h_body = (
                organ_share[b] * chain_transfer(se, t_organ[b], 1.0)
                + fast_share[b] * chain_transfer(se, t_fast[b], d_fast)
                + slow_share[b] * chain_transfer(se, t_slow[b], d_slow)
            )
            loop = h_hl * h_body
            if passes < 0:
                recirculation = 1.0 / (1.0 - loop)
            else:
                recirculation = 1.0 + 0.0j
                term = 1.0 + 0.0j
                for _ in range(passes):
                    term *= loop
                    recirculation += term
            out[b, k] = scale * box_transfer(s[k], bolus_s) * h_hl * recirculation
    return out


@numba.njit(cache=True, parallel=True)
def _organ_signals(
    arterial_mg_l: np.ndarray,
    grid_step_s: float,
    times_s: np.ndarray,
    window_first: int,
    sample_every: int,
    n_samples: int,
    organ_flow_ml_s: np.ndarray,
    organ_volume_ml: np.ndarray,
    period_s: np.ndarray,
    systolic_fraction: float,
    pulsatility: float,
    alpha_per_s: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Organ concentration samples (mg/L), peak time (s), peak (mg/L) and AUC (mg·s/L).

    ``times_s`` is the fine organ grid from 0; the window is ``times_s[window_first:]``
    and the output samples are every ``sample_every``-th point of it.
    """
    n = organ_flow_ml_s.size
    signal = np.empty((n, n_samples))
    peak_time = np.empty(n)
    peak = np.empty(n)
    auc = np.empty(n)
    for b in numba.prange(n):
        inflow = catmull_rom(arterial_mg_l[b], grid_step_s, times_s)
        volume = half_sine_cumulative_flow(
            times_s, organ_flow_ml_s[b], period_s[b], systolic_fraction, pulsatility
        )
        c = pulsatile_compartment(times_s, inflow, volume, organ_volume_ml[b], alpha_per_s[b])
        for j in range(n_samples):
            signal[b, j] = c[window_first + j * sample_every]
        best = window_first
        area = 0.0
        for i in range(window_first + 1, times_s.size):
            area += 0.5 * (c[i] + c[i - 1]) * (times_s[i] - times_s[i - 1])
            if c[i] > c[best]:
                best = i
        auc[b] = area
        t_best = times_s[best]
        c_best = c[best]
        if window_first < best < times_s.size - 1:
            # parabola through the three points around the discrete maximum
            h = times_s[best + 1] - times_s[best]
            left, right = c[best - 1], c[best + 1]
            curvature = left - 2.0 * c_best + right
            if curvature < 0.0:
                shift = 0.5 * (left - right) / curvature
                t_best += shift * h
                c_best -= 0.25 * (left - right) * shift
        peak_time[b] = t_best
        peak[b] = c_best
    return signal, peak_time, peak, auc


class PerfusionModel(Model):
    """Model 3: organ concentration of an intravenous contrast-agent bolus (module docs)."""

    name: ClassVar[str] = "perfusion"

    def __init__(self, space: ParameterSpace, variant: str | None = None) -> None:
        super().__init__(space, variant)
        self.settings = PerfusionSettings.from_options(space.options)  # settled: load_model
        # the file's outputs were checked against the shipped config/models/perfusion.yaml
        # when it was read: concentration is a signal of at least 2 samples
        self.n_samples = next(o.size for o in space.outputs if o.name == "concentration")
        self._grid_times, self._s, damping = damped_grid(
            self.settings.transform_period_s, self.settings.transform_step_s
        )
        self._undamp = np.exp(damping * self._grid_times)
        self._fine_times, self._window_first, self._sample_every = self._organ_grid()

    @property
    def sample_times_s(self) -> np.ndarray:
        """Times (s) of the ``concentration`` samples: equispaced over the window."""
        return self._fine_times[self._window_first :: self._sample_every][: self.n_samples]

    @property
    def organ_times_s(self) -> np.ndarray:
        """Fine time grid (s) on which the organ compartment is integrated."""
        return self._fine_times

    def _organ_grid(self) -> tuple[np.ndarray, int, int]:
        """Fine time grid (s) of the organ compartment: uniform steps of at most
        ``organ_max_step_s`` up to the window start, then a whole number of steps per
        output sample interval, so that the samples lie on the grid."""
        st = self.settings
        spacing = (st.window_end_s - st.window_start_s) / (self.n_samples - 1)
        every = max(1, int(np.ceil(spacing / st.organ_max_step_s - 1e-9)))
        n_window = (self.n_samples - 1) * every + 1
        window = st.window_start_s + np.arange(n_window) * (spacing / every)
        window[-1] = st.window_end_s
        if st.window_start_s > 0:
            n_lead = max(1, int(np.ceil(st.window_start_s / st.organ_max_step_s - 1e-9)))
            lead = np.arange(n_lead) * (st.window_start_s / n_lead)
            times = np.concatenate([lead, window])
            return times, n_lead, every
        return window, 0, every

    def _simulate(self, values: dict[str, np.ndarray]) -> SimulationResult:
        n = len(values["cardiac_output"])
        status, reason = ok_status(n)
        flows = circulation(values, self.settings)
        outputs = {
            "concentration": np.full((n, self.n_samples), np.nan),
            "peak_time": np.full(n, np.nan),
            "peak_concentration": np.full(n, np.nan),
            "area_under_curve": np.full(n, np.nan),
            "organ_flow": flows.organ_flow_ml_s.copy(),
        }
        misfit = ~(flows.slow_transit_s > 0)
        for i in np.flatnonzero(misfit):
            status[i] = CONSTRAINT_VIOLATED
            reason[i] = (
                f"recirculation_time={values['recirculation_time'][i]!r} s does not fit the "
                f"blood volume {flows.blood_volume_ml[i]:.0f} mL at cardiac output "
                f"{flows.cardiac_output_ml_s[i]:.1f} mL/s: the slow pathway would need a "
                f"mean transit of {flows.slow_transit_s[i]:.2f} s (must be > 0)"
            )
        # every sample of the batch at once: the batch size (``simulation.batch_size``, the
        # one batching knob) bounds memory, about 52 kB per sample (peak RSS growth)
        rows = np.flatnonzero(~misfit)
        if rows.size:
            signal, peak_time, peak, auc = self._transport(values, flows, rows)
            outputs["concentration"][rows] = signal
            outputs["peak_time"][rows] = peak_time
            outputs["peak_concentration"][rows] = peak
            outputs["area_under_curve"][rows] = auc
        block = np.column_stack(
            [
                outputs["concentration"],
                *(outputs[k][:, None] for k in outputs if k != "concentration"),
            ]
        )
        for i in np.flatnonzero(~np.isfinite(block).all(axis=1) & (status == OK)):
            status[i] = NON_FINITE
            reason[i] = "the organ concentration or a feature of it is not finite"
        extras = {
            "heart_lung_transit_s": flows.heart_lung_transit_s,
            "organ_transit_s": flows.organ_transit_s,
            "slow_pathway_transit_s": flows.slow_transit_s,
            "organ_flow_ratio": flows.organ_flow_ratio,
        }
        return SimulationResult(outputs=outputs, status=status, reason=reason, extras=extras)

    def arterial_concentration(
        self, values: dict[str, np.ndarray], flows: Circulation, rows: np.ndarray
    ) -> np.ndarray:
        """Arterial concentration (mg/L) of samples ``rows`` on the transform grid
        ``j·transform_step_s`` (shape ``(len(rows), N)``)."""
        st = self.settings
        spectra = _arterial_spectra(
            self._s,
            st.dose_mg,
            st.bolus_duration_s,
            -1 if st.recirculation_passes is None else st.recirculation_passes,
            flows.cardiac_output_ml_s[rows],
            values["elimination_rate"][rows],
            flows.heart_lung_transit_s[rows],
            st.heart_lung_dispersion,
            flows.organ_share[rows],
            flows.organ_transit_s[rows],
            flows.fast_share[rows],
            flows.fast_transit_s[rows],
            st.fast_pathway_dispersion,
            flows.slow_share[rows],
            flows.slow_transit_s[rows],
            st.slow_pathway_dispersion,
        )
        n_times = self._grid_times.size
        return np.stack(
            [invert_damped(row, n_times, st.transform_step_s, self._undamp) for row in spectra]
        )

    def _transport(
        self, values: dict[str, np.ndarray], flows: Circulation, rows: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        st = self.settings
        arterial = self.arterial_concentration(values, flows, rows)
        return _organ_signals(
            arterial,
            st.transform_step_s,
            self._fine_times,
            self._window_first,
            self._sample_every,
            self.n_samples,
            flows.organ_flow_ml_s[rows],
            flows.organ_volume_ml[rows],
            60.0 / values["heart_rate"][rows],
            st.systolic_fraction,
            st.organ_flow_pulsatility,
            values["elimination_rate"][rows],
        )

"""Outputs of the converged cycle: means, extremes, stroke volume, EDV, EF, cardiac output.

Every function takes ``observed`` (B, S + 1, n_observed), the observables of the final
cycle on a uniform grid of S intervals including both ends (as returned by
:func:`metacirc.models.solver.solve_periodic`), and the index of a channel; it returns a
(B,) array in the channel's unit. Definitions (every output is taken on the last cycle,
once the periodic steady state is reached):

- mean X = (1/T)∫X dt, by the trapezoid rule on the grid (for a periodic signal the
  rectangle rule, spectrally accurate for smooth signals);
- systolic/peak = maximum, diastolic = minimum, over the grid points;
- stroke volume SV = max V − min V of a ventricle; end-diastolic volume EDV = max V;
  ejection fraction EF = SV/EDV;
- cardiac output CO = mean outflow-valve flow (mL/s) × 60/1000, in L/min;
- the atrial "EDV" is the atrial volume at ventricular end-diastole, taken at the onset of
  ventricular contraction (the AV valve closes a few ms later, the atrium barely moves in
  between): :func:`value_at_phase`. The grid point of the largest ventricular volume is
  not used for it: the volume is flat during isovolumic contraction, so that point wanders
  along the plateau while the atrium's volume changes.
"""

from __future__ import annotations

import numpy as np

#: mL/s to L/min.
ML_PER_S_TO_L_PER_MIN = 60.0 / 1000.0


def _channel(observed: np.ndarray, channel: int) -> np.ndarray:
    if observed.ndim != 3:
        raise ValueError(
            f"observed must be (B, samples + 1, n_observed), got shape {observed.shape}"
        )
    if not 0 <= channel < observed.shape[2]:
        raise ValueError(f"channel {channel} outside 0..{observed.shape[2] - 1}")
    return observed[:, :, channel]


def cycle_mean(observed: np.ndarray, channel: int) -> np.ndarray:
    """Mean over the cycle (trapezoid rule on the grid), in the channel's unit."""
    x = _channel(observed, channel)
    intervals = x.shape[1] - 1
    return (0.5 * (x[:, 0] + x[:, -1]) + x[:, 1:-1].sum(axis=1)) / intervals


def cycle_max(observed: np.ndarray, channel: int) -> np.ndarray:
    """Maximum over the cycle's grid points (systolic or peak value)."""
    return _channel(observed, channel).max(axis=1)


def cycle_min(observed: np.ndarray, channel: int) -> np.ndarray:
    """Minimum over the cycle's grid points (diastolic value)."""
    return _channel(observed, channel).min(axis=1)


def stroke_volume(observed: np.ndarray, volume_channel: int) -> np.ndarray:
    """Stroke volume (mL): max V − min V of the ventricle's volume channel (mL)."""
    x = _channel(observed, volume_channel)
    return x.max(axis=1) - x.min(axis=1)


def end_diastolic_volume(observed: np.ndarray, volume_channel: int) -> np.ndarray:
    """End-diastolic volume (mL): the largest volume of the chamber over the cycle."""
    return cycle_max(observed, volume_channel)


def end_systolic_volume(observed: np.ndarray, volume_channel: int) -> np.ndarray:
    """End-systolic volume (mL): the smallest volume of the chamber over the cycle."""
    return cycle_min(observed, volume_channel)


def ejection_fraction(observed: np.ndarray, volume_channel: int) -> np.ndarray:
    """Ejection fraction (1): SV / EDV of the ventricle's volume channel."""
    return stroke_volume(observed, volume_channel) / end_diastolic_volume(observed, volume_channel)


def cardiac_output_l_min(observed: np.ndarray, flow_channel: int) -> np.ndarray:
    """Cardiac output (L/min): cycle mean of an outflow-valve flow channel (mL/s) × 0.06."""
    return cycle_mean(observed, flow_channel) * ML_PER_S_TO_L_PER_MIN


def value_at_maximum_of(observed: np.ndarray, channel: int, reference_channel: int) -> np.ndarray:
    """Value of ``channel`` at the grid point where ``reference_channel`` is largest.

    For the atrial "EDV": the atrial volume when the ventricle's volume peaks
    (ventricular end-diastole, AV-valve closure). The first such point wins a tie.
    """
    x = _channel(observed, channel)
    at = np.argmax(_channel(observed, reference_channel), axis=1)
    return x[np.arange(x.shape[0]), at]


def value_at_phase(observed: np.ndarray, channel: int, phase: float | np.ndarray) -> np.ndarray:
    """Value of ``channel`` at ``phase`` (fraction of the beat, 0..1) from the grid's start.

    Linear interpolation between grid points; ``phase`` a scalar or a (B,) array. For the
    atrial "EDV": the atrial volume at the onset of ventricular contraction.
    """
    x = _channel(observed, channel)
    intervals = x.shape[1] - 1
    position = np.broadcast_to(np.asarray(phase, dtype=float) % 1.0, (x.shape[0],)) * intervals
    left = np.minimum(np.floor(position).astype(int), intervals - 1)
    weight = position - left
    rows = np.arange(x.shape[0])
    return (1.0 - weight) * x[rows, left] + weight * x[rows, left + 1]

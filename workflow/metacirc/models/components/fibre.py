"""Single-fibre heart chamber: Arts geometry, Arts–Kerckhoffs active stress, passive stress.

A chamber is a thick-walled sphere of cavity volume ``V_cav`` (mL) and wall volume ``V_w``
(mL) in which all fibres carry the same stress. Arts et al. (1991) relate cavity pressure
to fibre stress, neglecting radial stress, by

    p_cav = σ_f / 3 · ln(1 + V_w / V_cav)

and fibre stretch to cavity volume by

    λ_f = ((1 + 3 V_cav / V_w) / (1 + 3 V_0 / V_w))^(1/3),   l_s = l_s0 · λ_f

with ``V_0`` the cavity volume at zero transmural pressure and ``l_s0`` (µm) the
sarcomere length there. The fibre stress is active plus passive, σ_f = σ_a + σ_p (kPa).

Active stress (Arts–Kerckhoffs, as in the ``cvbtk`` package), with a contractile-element
length ``l_c`` (µm) as a state of its own:

    σ_a = f_iso(l_c) · f_twitch(t_a, l_s) · E_a · (l_s − l_c)
    f_iso = T_0 · tanh²(a_l (l_c − l_c0))           for l_c ≥ l_c0, else 0
    f_twitch = tanh²(t_a / τ_r) · tanh²((t_max − t_a) / τ_d)   on 0 ≤ t_a ≤ t_max, else 0
    t_max = b · (l_s − l_d)
    dl_c/dt = (E_a (l_s − l_c) − 1) · v_0

``t_a`` is the time since the chamber's activation onset, modulo the heart period. The
series-elastic term ``E_a (l_s − l_c)`` equals 1 in an isometric twitch and falls as the
fibre shortens faster: a Hill-like force–velocity relation with ``v_0`` the unloaded
shortening velocity.

Passive stress: σ_p = c_1 (exp(c_2 (λ_f − 1)) − 1) for λ_f > 1, continued linearly with
the same slope (c_1 c_2 (λ_f − 1)) below, so that the law stays smooth through λ_f = 1.

Units: volumes mL, lengths µm, times s, velocity µm/s, stresses kPa, pressure mmHg.
Every function here acts on one sample (scalars) and is a ``numba.njit`` function, so that
a model's right-hand side can call it inside its own per-sample loop.
"""

from __future__ import annotations

import math

from metacirc.models.jit import numba

#: 1 kPa in mmHg.
KPA_TO_MMHG = 7.50062

#: Smallest cavity volume (mL) used in the geometry; guards ln(1 + V_w/V) against a cavity
#: driven empty by a failing sample (a physiological cavity never gets near it).
MIN_CAVITY_VOLUME_ML = 0.1


@numba.njit(cache=True)
def fibre_stretch(v_cav_ml: float, v_wall_ml: float, v0_ml: float) -> float:
    """Fibre stretch λ_f (1) of a chamber of cavity ``v_cav_ml`` and wall ``v_wall_ml``.

    ``v0_ml`` is the cavity volume at zero transmural pressure, where λ_f = 1.
    """
    v_cav = max(v_cav_ml, MIN_CAVITY_VOLUME_ML)
    ratio = (1.0 + 3.0 * v_cav / v_wall_ml) / (1.0 + 3.0 * v0_ml / v_wall_ml)
    return ratio ** (1.0 / 3.0)


@numba.njit(cache=True)
def passive_fibre_stress_kpa(stretch: float, c1_kpa: float, c2: float) -> float:
    """Passive fibre stress (kPa): exponential above λ_f = 1, linear below it."""
    strain = stretch - 1.0
    if strain > 0.0:
        return c1_kpa * (math.exp(c2 * strain) - 1.0)
    return c1_kpa * c2 * strain


@numba.njit(cache=True)
def _tanh(x: float) -> float:
    """tanh(x) for x >= 0 as 1 − 2/(e^{2x} + 1): one exp instead of libm's tanh (faster)."""
    return 1.0 - 2.0 / (math.exp(2.0 * x) + 1.0)


@numba.njit(cache=True)
def twitch(t_act_s: float, l_s_um: float, tau_r_s: float, tau_d_s: float,
           b_s_per_um: float, l_d_um: float) -> float:
    """Time course f_twitch (1) of the active stress at ``t_act_s`` after onset.

    The twitch lasts ``t_max = b (l_s − l_d)`` s: longer when the sarcomere is longer.
    """
    t_max = b_s_per_um * (l_s_um - l_d_um)
    if t_act_s < 0.0 or t_act_s > t_max:
        return 0.0
    rise = _tanh(t_act_s / tau_r_s)
    decay = _tanh((t_max - t_act_s) / tau_d_s)
    return rise * rise * decay * decay


@numba.njit(cache=True)
def isometric_stress_kpa(l_c_um: float, t0_kpa: float, a_l_per_um: float,
                         l_c0_um: float) -> float:
    """Length dependence f_iso (kPa) of the active stress: zero below ``l_c0_um``."""
    if l_c_um < l_c0_um:
        return 0.0
    g = _tanh(a_l_per_um * (l_c_um - l_c0_um))
    return t0_kpa * g * g


@numba.njit(cache=True)
def active_fibre_stress_kpa(l_s_um: float, l_c_um: float, t_act_s: float, t0_kpa: float,
                            e_a_per_um: float, a_l_per_um: float, l_c0_um: float,
                            tau_r_s: float, tau_d_s: float, b_s_per_um: float,
                            l_d_um: float) -> float:
    """Active fibre stress σ_a (kPa) of the Arts–Kerckhoffs law.

    The twitch is evaluated first: outside it (diastole) the length dependence is not
    needed, which saves its tanh for about half of the beat.
    """
    f_twitch = twitch(t_act_s, l_s_um, tau_r_s, tau_d_s, b_s_per_um, l_d_um)
    if f_twitch == 0.0:
        return 0.0
    f_iso = isometric_stress_kpa(l_c_um, t0_kpa, a_l_per_um, l_c0_um)
    return f_iso * f_twitch * e_a_per_um * (l_s_um - l_c_um)


@numba.njit(cache=True)
def contractile_length_rate_um_per_s(l_s_um: float, l_c_um: float, e_a_per_um: float,
                                     v0_um_per_s: float) -> float:
    """dl_c/dt (µm/s): the contractile element relaxes towards ``l_s − 1/E_a``."""
    return (e_a_per_um * (l_s_um - l_c_um) - 1.0) * v0_um_per_s


@numba.njit(cache=True)
def cavity_pressure_mmhg(v_cav_ml: float, v_wall_ml: float, fibre_stress_kpa: float) -> float:
    """Cavity pressure (mmHg) of a chamber whose fibres carry ``fibre_stress_kpa``."""
    v_cav = max(v_cav_ml, MIN_CAVITY_VOLUME_ML)
    return fibre_stress_kpa / 3.0 * math.log(1.0 + v_wall_ml / v_cav) * KPA_TO_MMHG


@numba.njit(cache=True)
def beat_phase_s(t_s: float, period_s: float) -> float:
    """Time since the start of the current beat (s), in ``[0, period_s)``."""
    phase = t_s - period_s * math.floor(t_s / period_s)
    return phase if phase < period_s else phase - period_s


@numba.njit(cache=True)
def activation_time_s(phase_s: float, onset_s: float, period_s: float) -> float:
    """Time since the latest activation onset (s), in ``[0, period_s)``.

    ``phase_s`` is the time in the beat (:func:`beat_phase_s`) and ``onset_s`` the
    activation onset in the beat, 0 <= onset_s < period_s.
    """
    tau = phase_s - onset_s
    return tau + period_s if tau < 0.0 else tau


@numba.njit(cache=True)
def fibre_chamber(v_cav_ml: float, l_c_um: float, t_act_s: float, v_wall_ml: float,
                  v0_ml: float, t0_kpa: float, c1_kpa: float, c2: float, b_s_per_um: float,
                  l_s0_um: float, e_a_per_um: float, a_l_per_um: float, l_c0_um: float,
                  tau_r_s: float, tau_d_s: float, l_d_um: float,
                  v0_um_per_s: float) -> tuple[float, float]:
    """Cavity pressure (mmHg) and dl_c/dt (µm/s) of one single-fibre chamber.

    ``t_act_s`` is the time since activation onset (see :func:`activation_time_s`).
    """
    stretch = fibre_stretch(v_cav_ml, v_wall_ml, v0_ml)
    l_s = l_s0_um * stretch
    sigma_a = active_fibre_stress_kpa(l_s, l_c_um, t_act_s, t0_kpa, e_a_per_um, a_l_per_um,
                                      l_c0_um, tau_r_s, tau_d_s, b_s_per_um, l_d_um)
    sigma_p = passive_fibre_stress_kpa(stretch, c1_kpa, c2)
    pressure = cavity_pressure_mmhg(v_cav_ml, v_wall_ml, sigma_a + sigma_p)
    rate = contractile_length_rate_um_per_s(l_s, l_c_um, e_a_per_um, v0_um_per_s)
    return pressure, rate


@numba.njit(cache=True)
def fibre_chamber_elastance(v_cav_ml: float, l_c_um: float, t_act_s: float, v_wall_ml: float,
                            v0_ml: float, t0_kpa: float, c1_kpa: float, c2: float,
                            b_s_per_um: float, l_s0_um: float, e_a_per_um: float,
                            a_l_per_um: float, l_c0_um: float, tau_r_s: float, tau_d_s: float,
                            l_d_um: float) -> float:
    """Instantaneous chamber stiffness ∂p_cav/∂V_cav (mmHg/mL) at fixed l_c and time.

    Analytic. During contraction the series elastic element (∂σ_a/∂l_s ≈
    f_iso·f_twitch·E_a) makes the chamber far stiffer than its passive wall, which sets
    the step an explicit integrator can take when the chamber is coupled through an open
    valve.
    """
    v_cav = max(v_cav_ml, MIN_CAVITY_VOLUME_ML)
    stretch = fibre_stretch(v_cav, v_wall_ml, v0_ml)
    l_s = l_s0_um * stretch
    f_iso = isometric_stress_kpa(l_c_um, t0_kpa, a_l_per_um, l_c0_um)
    f_twitch = 0.0
    df_twitch_dls = 0.0
    t_max = b_s_per_um * (l_s - l_d_um)
    if 0.0 <= t_act_s <= t_max:
        rise = _tanh(t_act_s / tau_r_s)
        decay = _tanh((t_max - t_act_s) / tau_d_s)
        f_twitch = rise * rise * decay * decay
        df_twitch_dls = rise * rise * 2.0 * decay * (1.0 - decay * decay) * b_s_per_um / tau_d_s
    series = e_a_per_um * (l_s - l_c_um)
    sigma = f_iso * f_twitch * series + passive_fibre_stress_kpa(stretch, c1_kpa, c2)
    strain = stretch - 1.0
    dsigma_p_dstretch = c1_kpa * c2 * (math.exp(c2 * strain) if strain > 0.0 else 1.0)
    dsigma_a_dls = f_iso * (f_twitch * e_a_per_um + df_twitch_dls * series)
    dstretch_dv = 1.0 / (stretch * stretch * (v_wall_ml + 3.0 * v0_ml))
    dsigma_dv = (dsigma_a_dls * l_s0_um + dsigma_p_dstretch) * dstretch_dv
    log_term = math.log(1.0 + v_wall_ml / v_cav)
    dlog_dv = -v_wall_ml / (v_cav * (v_cav + v_wall_ml))
    return (dsigma_dv * log_term + sigma * dlog_dv) / 3.0 * KPA_TO_MMHG

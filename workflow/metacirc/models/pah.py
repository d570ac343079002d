"""Model 2: pulmonary arterial hypertension and a Potts shunt.

The paper names the model's inputs and outputs but publishes no equations (nor is its
source, Pant et al. 2022, at hand with its appendix): the model is rebuilt here from
public component formulations, and its uncertain choices are named options of
``config/models/pah.yaml``, which also holds the paediatric defaults and input ranges.

Four single-fibre chambers (:mod:`metacirc.models.components.fibre`) drive a closed loop::

    RA -tricuspid-> RV -pulmonary valve-> main PA (C)
        main PA -Rp-> left PA bed (C) -Rd-> pulmonary veins (C)
        main PA -Rp-> right PA bed (C) -Rd-> pulmonary veins
    pulmonary veins -R-> LA -mitral-> LV -aortic valve-> ascending aorta (C)
        ascending aorta -Rp-> upper-body bed (C) -Rd-> systemic veins (C)
        ascending aorta -R_arch (aortic arch)-> descending aorta (C)
        descending aorta -Rp-> lower-body bed (C) -Rd-> systemic veins
    systemic veins -R-> RA
    Potts shunt: main PA (option ``shunt_origin: main_pa``, default) or left PA bed
        (``left_pa``) -> descending aorta, ΔP = R_sh·Q + K_sh·Q|Q|

The shunt leaves the left PA at its inlet; in this lumped topology the left PA's inlet has
the main-PA pressure (the left PA's own impedance is the proximal resistance Rp of its
bed), hence the default ``main_pa``. With ``left_pa`` the shunt starts downstream of Rp and
sees the lower bed pressure (less shunt flow, reversed at high r).

The upper-body vessels branch from the ascending aorta, ahead of the arch resistance that
leads to the descending aorta (where the shunt enters), so the shunt's desaturated flow
reaches the lower body first, as after a real Potts shunt.

Resistance split: PVR is the left and right branches in parallel, the left one taking
the share ``pa_left_flow_fraction`` of the flow (default 0.45); SVR likewise the upper and
lower body (``upper_body_flow_fraction``, default 0.35). Within a branch of resistance R,
Rp = R·r/(1 + r) and Rd = R/(1 + r) with r = Rp:Rd.

Shunt: Poiseuille resistance R_sh = 8μl/(π(d/2)⁴) and convective loss K_sh = k·ρ/(2A²),
A = πd²/4, both in CGS divided by 1333.22 (mmHg·s/mL and mmHg·s²/mL²). ``k_shunt`` is the
dimensionless loss coefficient k. The paper labels its UQ value "k_shunt = 3.0
mL²/(mmHg·s²)"; read literally that unit would make the shunt law ΔP = Q²/k, which at
d = 10 mm and Q ≈ 25 mL/s gives a 200 mmHg gradient (no flow through a 1 cm shunt), and
it has no diameter dependence. With k dimensionless, k = 3.0 and d = 7.6 mm give a mean
gradient of about 2.4 mmHg, nearly equal PA and aortic pressures, Qp:Qs ≈ 0.83, LV output
−8 % and RV output +11 % at the default parameters (Pant et al. 2022 report nearly equal
pressures, Qp:Qs 0.72, −16 % and +18 %). The
label is therefore taken as a misprint: k_shunt here is the dimensionless coefficient, and
its range 0.5–3 and the paper's value 3.0 are used as they are.

Variants (one definition, same states): ``post`` (default, shunt open) and ``pre``
(pre-intervention: the shunt flow is zero whatever d_shunt and k_shunt are).

States: 13 volumes (mL): the four cavities and nine compliant vessels (stressed volumes,
P = V/C), and four contractile lengths l_c (µm), which are not volumes and are left out of
the blood volume. Every flow leaves one compartment and enters another, so the blood
volume (the sum of the 13 volumes) is conserved by construction.

Numerics: the shared batched RK4 solver (:mod:`metacirc.models.solver`). A contracting
single-fibre chamber is stiff (its series elastic element gives ∂p/∂V of tens of mmHg/mL)
and, through an open valve, limits the explicit step; how much depends on the sample.
:meth:`PahModel.solve` therefore refines the step per sample (the solver's
:func:`~metacirc.models.solver.solve_refined`): a sample whose estimated fastest rate times
the step exceeds ``stiffness_limit`` (or which fails) is solved again with twice the steps;
one still above the limit at ``max_steps_per_cycle`` gets the status ``too_stiff``.

Periodic state: the solver's test bounds each state's drift over the final beat by
``tolerance`` of its own scale, but Qp:Qs, the ratio of two mean flows, rests on the drift of
seven volumes together against the stroke volume (1e-3 left Qp:Qs up to 2e-3 off 1 without
a shunt). :meth:`PahModel.solve` therefore also tests the quantity itself: the final beat's
mean-flow balance (Q_p + Q_shunt − Q_s)/Q_s, taken exactly from the volumes
(:func:`flow_imbalance`), must be within ``flow_balance_tolerance`` (1e-4); a sample that
misses it is continued with a tighter state tolerance (the solver's
:class:`~metacirc.models.solver.BalanceContinuation`). These settings are the ``solver``
section of the model's options, the layout of every model's (:func:`solver_settings`).
With ``tolerance`` 1e-4 the continuation is rarely needed (none of 1,200 default-design
samples), and each run costs about one beat more than at 1e-3.
Outputs: :func:`cycle_outputs`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from metacirc.models import cycle_outputs as co
from metacirc.models.base import (
    NON_FINITE,
    NOT_CONVERGED,
    OK,
    TOO_STIFF,
    Model,
    SimulationResult,
    ok_status,
)
from metacirc.models.catalog import shipped_space, variants_of
from metacirc.models.components.fibre import (
    activation_time_s,
    beat_phase_s,
    fibre_chamber,
    fibre_chamber_elastance,
)
from metacirc.models.components.valves import VALVE_R_MAX, VALVE_STEEPNESS, valve_flow
from metacirc.models.components.vessels import MMHG_IN_DYN_CM2, quadratic_resistance_flow
from metacirc.models.jit import numba
from metacirc.models.option_checks import SHUNT_ORIGINS
from metacirc.models.solver import (
    BalanceContinuation,
    PeriodicOptions,
    RefinedSolution,
    StepRefinement,
    model_function,
    solve_refined,
)

# --------------------------------------------------------------------------------------
# Inputs: every parameter of the model, in the order of the parameter row (the indices
# below). The names are those of the shipped config/models/pah.yaml, in the code's own
# order (tests/test_options.py checks that they are the same; a study's own file is
# checked against the shipped one when it is read).
# --------------------------------------------------------------------------------------
INPUT_NAMES: tuple[str, ...] = (
    # The ten metamodel inputs (sampled).
    "pulmonary_vascular_resistance", "systemic_vascular_resistance", "shunt_diameter",
    "shunt_loss_coefficient", "ventricular_max_active_stress", "rv_unloaded_volume",
    "rv_wall_volume", "ra_wall_volume", "proximal_distal_resistance_ratio",
    "rv_activation_onset",
    # Heart.
    "heart_rate", "lv_wall_volume", "la_wall_volume", "lv_unloaded_volume",
    "la_unloaded_volume", "ra_unloaded_volume", "atrial_max_active_stress",
    "lv_activation_onset", "la_activation_onset", "ra_activation_onset",
    "ventricular_passive_scale", "ventricular_passive_exponent", "atrial_passive_scale",
    "atrial_passive_exponent", "ventricular_twitch_duration_slope",
    "atrial_twitch_duration_slope", "twitch_rise_time", "twitch_decay_time",
    "sarcomere_reference_length", "series_elastic_stiffness", "isometric_length_slope",
    "contractile_reference_length", "twitch_length_offset", "unloaded_shortening_velocity",
    # Circulation.
    "ascending_aorta_compliance", "descending_aorta_compliance", "upper_body_compliance",
    "lower_body_compliance", "systemic_venous_compliance", "main_pa_compliance",
    "left_pa_compliance", "right_pa_compliance", "pulmonary_venous_compliance",
    "aortic_arch_resistance", "systemic_venous_resistance", "pulmonary_venous_resistance",
    "pa_left_flow_fraction", "upper_body_flow_fraction", "blood_volume",
    "inflow_valve_resistance", "outflow_valve_resistance",
    # Shunt.
    "shunt_length", "blood_viscosity", "blood_density",
)

(
    PVR, SVR, D_SHUNT, K_SHUNT, T0_V, V0_RV, VW_RV, VW_RA, RATIO, ON_RV,
    HR, VW_LV, VW_LA, V0_LV, V0_LA, V0_RA, T0_A, ON_LV, ON_LA, ON_RA,
    C1_V, C2_V, C1_A, C2_A, B_V, B_A, TAU_R, TAU_D, LS0, E_A, A_L, LC0, L_D, V_0,
    C_AA, C_DA, C_UB, C_LB, C_SV, C_MPA, C_LPA, C_RPA, C_PV,
    R_ARCH, R_SV, R_PV, F_LPA, F_UB, V_BLOOD, R_VALVE_IN, R_VALVE_OUT,
    L_SHUNT, MU_BLOOD, RHO_BLOOD,
) = range(len(INPUT_NAMES))

# Derived entries of the parameter row, after the inputs: the period, conductances
# (mL/(s·mmHg)) of the bed resistances and connections and elastances (mmHg/mL) of the
# vessels (so that the right-hand side multiplies instead of dividing), shunt constants,
# switches and valve constants.
N_INPUTS = len(INPUT_NAMES)
(
    PERIOD, GP_LPA, GD_LPA, GP_RPA, GD_RPA, GP_UB, GD_UB, GP_LB, GD_LB, G_ARCH, G_SV, G_PV,
    E_MPA, E_LPA, E_RPA, E_PV, E_AA, E_DA, E_UB, E_LB, E_SV,
    R_SHUNT, K_SHUNT_LOSS, SHUNT_OPEN, SHUNT_FROM_MAIN, LOG10_R_IN, LOG10_R_OUT, LOG10_R_CLOSED,
    VALVE_SLOPE,
) = range(N_INPUTS, N_INPUTS + 29)
N_PARAMS = N_INPUTS + 29

# --------------------------------------------------------------------------------------
# States.
# --------------------------------------------------------------------------------------
STATE_NAMES: tuple[str, ...] = (
    "ra_volume", "rv_volume", "la_volume", "lv_volume",
    "main_pa_volume", "left_pa_volume", "right_pa_volume", "pulmonary_venous_volume",
    "ascending_aorta_volume", "descending_aorta_volume", "upper_body_volume",
    "lower_body_volume", "systemic_venous_volume",
    "ra_contractile_length", "rv_contractile_length", "la_contractile_length",
    "lv_contractile_length",
)
(
    S_RA, S_RV, S_LA, S_LV, S_MPA, S_LPA, S_RPA, S_PV, S_AA, S_DA, S_UB, S_LB, S_SV,
    S_LC_RA, S_LC_RV, S_LC_LA, S_LC_LV,
) = range(len(STATE_NAMES))
N_STATES = len(STATE_NAMES)
#: The states that hold blood (mL); their sum is the conserved blood volume.
VOLUME_STATES = slice(S_RA, S_SV + 1)

# --------------------------------------------------------------------------------------
# Observables on the output grid of the final beat.
# --------------------------------------------------------------------------------------
OBSERVABLE_NAMES: tuple[str, ...] = (
    "rv_volume_ml", "lv_volume_ml", "aortic_pressure_mmhg", "pa_pressure_mmhg",
    "shunt_gradient_mmhg", "pulmonary_flow_ml_s", "systemic_flow_ml_s", "shunt_flow_ml_s",
    "lv_pressure_mmhg", "rv_pressure_mmhg", "la_pressure_mmhg", "ra_pressure_mmhg",
    "stiffness_per_s", "left_side_volume_ml",
)
(
    O_V_RV, O_V_LV, O_P_AO, O_P_PA, O_DP_SHUNT, O_Q_P, O_Q_S, O_Q_SHUNT,
    O_P_LV, O_P_RV, O_P_LA, O_P_RA, O_STIFFNESS, O_LEFT_SIDE_VOLUME,
) = range(len(OBSERVABLE_NAMES))
N_OBSERVED = len(OBSERVABLE_NAMES)



@numba.njit(cache=True)
def _chamber(y, p, phase, s_vol, s_lc, vw, v0, t0, onset, c1, c2, b):
    """Pressure (mmHg) and dl_c/dt (µm/s) of the chamber held in states ``s_vol``, ``s_lc``.

    ``phase``: time in the beat (s).
    """
    t_act = activation_time_s(phase, p[onset], p[PERIOD])
    return fibre_chamber(y[s_vol], y[s_lc], t_act, p[vw], p[v0], p[t0], p[c1], p[c2], p[b],
                         p[LS0], p[E_A], p[A_L], p[LC0], p[TAU_R], p[TAU_D], p[L_D], p[V_0])


@numba.njit(cache=True)
def _elastance(y, p, phase, s_vol, s_lc, vw, v0, t0, onset, c1, c2, b):
    """Stiffness ∂p/∂V (mmHg/mL) of the chamber held in states ``s_vol``, ``s_lc``."""
    t_act = activation_time_s(phase, p[onset], p[PERIOD])
    return fibre_chamber_elastance(y[s_vol], y[s_lc], t_act, p[vw], p[v0], p[t0], p[c1], p[c2],
                                   p[b], p[LS0], p[E_A], p[A_L], p[LC0], p[TAU_R], p[TAU_D],
                                   p[L_D])


@numba.njit(cache=True)
def _conductance(flow, dp):
    """Conductance Q/ΔP (mL/(s·mmHg)) of a valve at its present flow and pressure drop."""
    return flow / dp if dp != 0.0 else 0.0


@numba.njit(cache=True)
def _evaluate(t, y, p, dydt, obs, with_observables):
    """Right-hand side of one state into ``dydt``; observables into ``obs`` if asked.

    dydt: volume balances (mL/s) of the 13 compartments and dl_c/dt (µm/s) of the four
    chambers. ``obs`` (when ``with_observables``): :data:`OBSERVABLE_NAMES` in mL, mmHg
    and mL/s. One function for both, so that the observables are the very pressures and
    flows the integrator uses.
    """
    phase = beat_phase_s(t, p[PERIOD])
    p_ra, dlc_ra = _chamber(y, p, phase, S_RA, S_LC_RA, VW_RA, V0_RA, T0_A, ON_RA, C1_A, C2_A, B_A)
    p_rv, dlc_rv = _chamber(y, p, phase, S_RV, S_LC_RV, VW_RV, V0_RV, T0_V, ON_RV, C1_V, C2_V, B_V)
    p_la, dlc_la = _chamber(y, p, phase, S_LA, S_LC_LA, VW_LA, V0_LA, T0_A, ON_LA, C1_A, C2_A, B_A)
    p_lv, dlc_lv = _chamber(y, p, phase, S_LV, S_LC_LV, VW_LV, V0_LV, T0_V, ON_LV, C1_V, C2_V, B_V)
    p_mpa = y[S_MPA] * p[E_MPA]
    p_lpa = y[S_LPA] * p[E_LPA]
    p_rpa = y[S_RPA] * p[E_RPA]
    p_pv = y[S_PV] * p[E_PV]
    p_aa = y[S_AA] * p[E_AA]
    p_da = y[S_DA] * p[E_DA]
    p_ub = y[S_UB] * p[E_UB]
    p_lb = y[S_LB] * p[E_LB]
    p_sv = y[S_SV] * p[E_SV]
    r_in, r_out, r_closed, k = p[LOG10_R_IN], p[LOG10_R_OUT], p[LOG10_R_CLOSED], p[VALVE_SLOPE]
    q_tricuspid = valve_flow(p_ra, p_rv, r_in, r_closed, k)
    q_pulmonary = valve_flow(p_rv, p_mpa, r_out, r_closed, k)
    q_mitral = valve_flow(p_la, p_lv, r_in, r_closed, k)
    q_aortic = valve_flow(p_lv, p_aa, r_out, r_closed, k)
    q_lpa_in = (p_mpa - p_lpa) * p[GP_LPA]
    q_rpa_in = (p_mpa - p_rpa) * p[GP_RPA]
    q_lpa_out = (p_lpa - p_pv) * p[GD_LPA]
    q_rpa_out = (p_rpa - p_pv) * p[GD_RPA]
    q_pv_out = (p_pv - p_la) * p[G_PV]
    q_ub_in = (p_aa - p_ub) * p[GP_UB]
    q_arch = (p_aa - p_da) * p[G_ARCH]
    q_lb_in = (p_da - p_lb) * p[GP_LB]
    q_ub_out = (p_ub - p_sv) * p[GD_UB]
    q_lb_out = (p_lb - p_sv) * p[GD_LB]
    q_sv_out = (p_sv - p_ra) * p[G_SV]
    from_main = p[SHUNT_FROM_MAIN] > 0.0
    p_origin = p_mpa if from_main else p_lpa
    q_shunt = 0.0
    if p[SHUNT_OPEN] > 0.0:
        q_shunt = quadratic_resistance_flow(p_origin, p_da, p[R_SHUNT], p[K_SHUNT_LOSS])
    shunt_from_mpa = q_shunt if from_main else 0.0
    dydt[S_RA] = q_sv_out - q_tricuspid
    dydt[S_RV] = q_tricuspid - q_pulmonary
    dydt[S_MPA] = q_pulmonary - q_lpa_in - q_rpa_in - shunt_from_mpa
    dydt[S_LPA] = q_lpa_in - q_lpa_out - (q_shunt - shunt_from_mpa)
    dydt[S_RPA] = q_rpa_in - q_rpa_out
    dydt[S_PV] = q_lpa_out + q_rpa_out - q_pv_out
    dydt[S_LA] = q_pv_out - q_mitral
    dydt[S_LV] = q_mitral - q_aortic
    dydt[S_AA] = q_aortic - q_ub_in - q_arch
    dydt[S_DA] = q_arch + q_shunt - q_lb_in
    dydt[S_UB] = q_ub_in - q_ub_out
    dydt[S_LB] = q_lb_in - q_lb_out
    dydt[S_SV] = q_ub_out + q_lb_out - q_sv_out
    dydt[S_LC_RA] = dlc_ra
    dydt[S_LC_RV] = dlc_rv
    dydt[S_LC_LA] = dlc_la
    dydt[S_LC_LV] = dlc_lv
    if with_observables:
        obs[O_V_RV] = y[S_RV]
        obs[O_V_LV] = y[S_LV]
        obs[O_P_AO] = p_aa
        obs[O_P_PA] = p_mpa
        obs[O_DP_SHUNT] = p_origin - p_da
        obs[O_Q_P] = q_lpa_out + q_rpa_out
        obs[O_Q_S] = q_ub_out + q_lb_out
        obs[O_Q_SHUNT] = q_shunt
        obs[O_P_LV] = p_lv
        obs[O_P_RV] = p_rv
        obs[O_P_LA] = p_la
        obs[O_P_RA] = p_ra
        # Stiffness estimate: the fastest valve-coupled mode between two compartments
        # relaxes at about (E_up + E_down)·G_valve (1/s); the largest one over the beat
        # tells whether the RK4 step resolves it (see PahModel._simulate).
        e_ra = _elastance(y, p, phase, S_RA, S_LC_RA, VW_RA, V0_RA, T0_A, ON_RA, C1_A, C2_A, B_A)
        e_rv = _elastance(y, p, phase, S_RV, S_LC_RV, VW_RV, V0_RV, T0_V, ON_RV, C1_V, C2_V, B_V)
        e_la = _elastance(y, p, phase, S_LA, S_LC_LA, VW_LA, V0_LA, T0_A, ON_LA, C1_A, C2_A, B_A)
        e_lv = _elastance(y, p, phase, S_LV, S_LC_LV, VW_LV, V0_LV, T0_V, ON_LV, C1_V, C2_V, B_V)
        obs[O_STIFFNESS] = max(
            (e_ra + e_rv) * _conductance(q_tricuspid, p_ra - p_rv),
            (e_rv + p[E_MPA]) * _conductance(q_pulmonary, p_rv - p_mpa),
            (e_la + e_lv) * _conductance(q_mitral, p_la - p_lv),
            (e_lv + p[E_AA]) * _conductance(q_aortic, p_lv - p_aa),
            (e_la + p[E_PV]) * p[G_PV],
            (e_ra + p[E_SV]) * p[G_SV],
        )
        # Blood between the lungs' and the systemic beds' distal resistances (mL): it
        # gains Q_p + Q_shunt − Q_s, so its change over a beat is that beat's mean-flow
        # imbalance times the period, exactly (see flow_imbalance).
        obs[O_LEFT_SIDE_VOLUME] = (y[S_PV] + y[S_LA] + y[S_LV] + y[S_AA] + y[S_DA]
                                   + y[S_UB] + y[S_LB])


@model_function
def pah_rhs(t, y, p, dydt):
    """dy/dt of the PAH model: volume balances (mL/s) and dl_c/dt (µm/s)."""
    _evaluate(t, y, p, dydt, dydt, False)


@model_function
def pah_observe(t, y, p, out):
    """Observables of :data:`OBSERVABLE_NAMES` (mL, mmHg, mL/s) at time ``t``."""
    dydt = np.empty(N_STATES)
    _evaluate(t, y, p, dydt, out, True)


@numba.njit(cache=True)
def _derive_row(row, shunt_open, shunt_from_main, valve_r_closed, valve_steepness):
    """Fill the derived entries of one parameter row from its inputs (in place).

    Period (s); conductances of the proximal and distal resistances of the four beds, of
    the arch and of the venous connections (mL/(s·mmHg)); elastances 1/C of the vessels
    (mmHg/mL); the shunt's Poiseuille resistance (mmHg·s/mL) and loss K (mmHg·s²/mL²)
    from its diameter (mm), length (cm), the blood viscosity (P) and density (g/mL);
    switches; valve constants.
    """
    row[PERIOD] = 60.0 / row[HR]
    ratio = row[RATIO]
    branches = (
        (row[PVR] / row[F_LPA], GP_LPA, GD_LPA),
        (row[PVR] / (1.0 - row[F_LPA]), GP_RPA, GD_RPA),
        (row[SVR] / row[F_UB], GP_UB, GD_UB),
        (row[SVR] / (1.0 - row[F_UB]), GP_LB, GD_LB),
    )
    for total, i_p, i_d in branches:
        row[i_p] = (1.0 + ratio) / (total * ratio)
        row[i_d] = (1.0 + ratio) / total
    row[G_ARCH] = 1.0 / row[R_ARCH]
    row[G_SV] = 1.0 / row[R_SV]
    row[G_PV] = 1.0 / row[R_PV]
    compliances = (
        (C_MPA, E_MPA), (C_LPA, E_LPA), (C_RPA, E_RPA), (C_PV, E_PV), (C_AA, E_AA),
        (C_DA, E_DA), (C_UB, E_UB), (C_LB, E_LB), (C_SV, E_SV),
    )
    for i_c, i_e in compliances:
        row[i_e] = 1.0 / row[i_c]
    radius_cm = 0.05 * row[D_SHUNT]
    area_cm2 = np.pi * radius_cm * radius_cm
    row[R_SHUNT] = (8.0 * row[MU_BLOOD] * row[L_SHUNT]
                    / (np.pi * radius_cm * radius_cm * radius_cm * radius_cm) / MMHG_IN_DYN_CM2)
    row[K_SHUNT_LOSS] = (row[K_SHUNT] * row[RHO_BLOOD] / (2.0 * area_cm2 * area_cm2)
                         / MMHG_IN_DYN_CM2)
    row[SHUNT_OPEN] = 1.0 if shunt_open else 0.0
    row[SHUNT_FROM_MAIN] = 1.0 if shunt_from_main else 0.0
    row[LOG10_R_IN] = np.log10(row[R_VALVE_IN])
    row[LOG10_R_OUT] = np.log10(row[R_VALVE_OUT])
    row[LOG10_R_CLOSED] = np.log10(valve_r_closed)
    row[VALVE_SLOPE] = valve_steepness


@numba.njit(cache=True)
def _initial_state(row, y):
    """A starting state near the periodic one (in place): blood spread by guessed pressures.

    Cavities start slightly above their unloaded volumes and contractile lengths at the
    sarcomere's resting length; each vessel holds C·P at a typical pressure of its place;
    the rest of the blood volume goes to the systemic veins (if the guesses hold more blood
    than there is, every vessel is scaled down to fit).
    """
    y[S_RA] = 1.5 * row[V0_RA]
    y[S_RV] = 1.5 * row[V0_RV]
    y[S_LA] = 1.5 * row[V0_LA]
    y[S_LV] = 1.5 * row[V0_LV]
    rest = row[LS0] - 1.0 / row[E_A]
    y[S_LC_RA] = rest
    y[S_LC_RV] = rest
    y[S_LC_LA] = rest
    y[S_LC_LV] = rest
    y[S_MPA] = 60.0 * row[C_MPA]
    y[S_LPA] = 55.0 * row[C_LPA]
    y[S_RPA] = 55.0 * row[C_RPA]
    y[S_PV] = 10.0 * row[C_PV]
    y[S_AA] = 70.0 * row[C_AA]
    y[S_DA] = 70.0 * row[C_DA]
    y[S_UB] = 40.0 * row[C_UB]
    y[S_LB] = 40.0 * row[C_LB]
    cavities = y[S_RA] + y[S_RV] + y[S_LA] + y[S_LV]
    vessels = 0.0
    for i in range(S_MPA, S_LB + 1):
        vessels += y[i]
    available = row[V_BLOOD] - cavities
    venous = 4.0 * row[C_SV]
    if vessels + venous > available:
        scale = max(available, 0.0) / (vessels + venous)
        for i in range(S_MPA, S_LB + 1):
            y[i] *= scale
        venous *= scale
    else:
        venous = available - vessels
    y[S_SV] = venous


@numba.njit(cache=True)
def _prepare(inputs, shunt_open, shunt_from_main, valve_r_closed, valve_steepness, params, y0):
    """Parameter rows and initial states of a batch, one sample at a time."""
    for b in range(inputs.shape[0]):
        for j in range(N_INPUTS):
            params[b, j] = inputs[b, j]
        _derive_row(params[b], shunt_open, shunt_from_main, valve_r_closed, valve_steepness)
        _initial_state(params[b], y0[b])


def prepare_batch(
    values: dict[str, np.ndarray], variant: str = "post", shunt_origin: str = "main_pa"
) -> tuple[np.ndarray, np.ndarray]:
    """Parameter rows (B, :data:`N_PARAMS`) and initial states (B, :data:`N_STATES`).

    ``values`` maps every name of :data:`INPUT_NAMES` to a (B,) array in its yaml unit.
    """
    missing = [n for n in INPUT_NAMES if n not in values]
    if missing:
        raise KeyError(f"pah: inputs {missing} are missing; the model needs {list(INPUT_NAMES)}")
    if shunt_origin not in SHUNT_ORIGINS:
        raise ValueError(
            f"pah: option shunt_origin={shunt_origin!r}; allowed are {list(SHUNT_ORIGINS)}"
        )
    inputs = np.ascontiguousarray(
        np.stack([np.asarray(values[n], dtype=np.float64) for n in INPUT_NAMES], axis=1)
    )
    n = inputs.shape[0]
    params = np.empty((n, N_PARAMS))
    y0 = np.empty((n, N_STATES))
    _prepare(inputs, variant == "post", shunt_origin == "main_pa", VALVE_R_MAX, VALVE_STEEPNESS,
             params, y0)
    return params, y0


#: Continuation rounds of a sample whose final beat misses the flow balance (see
#: :meth:`PahModel.solve`); each divides the state tolerance by :data:`BALANCE_TIGHTENING`.
BALANCE_ROUNDS = 3
BALANCE_TIGHTENING = 10.0


def flow_imbalance(observed: np.ndarray, period_s: np.ndarray) -> np.ndarray:
    """Mean-flow imbalance (Q_p + Q_shunt − Q_s)/Q_s of the final beat (B,), dimensionless.

    Q_p, Q_s: the beat's mean flows through the lungs' and the systemic beds' distal
    resistances, Q_shunt the shunt's (PA to aorta). Taken as the change over the beat of
    the blood between those resistances (observable ``left_side_volume_ml``, which gains
    Q_p + Q_shunt − Q_s), over the period (s) times the mean Q_s: exact for the integrated
    beat, where the mean of the sampled shunt flow (sharp systolic peaks on 200 points)
    is off by a few 1e-4 of Q_s. Zero on the periodic state; without a shunt it is
    Qp:Qs − 1 (to the trapezoid error of the two smooth bed flows, about 1e-6).
    """
    gained_ml = observed[:, -1, O_LEFT_SIDE_VOLUME] - observed[:, 0, O_LEFT_SIDE_VOLUME]
    return gained_ml / (period_s * co.cycle_mean(observed, O_Q_S))


def solver_settings(
    solver: dict[str, Any],
) -> tuple[PeriodicOptions, StepRefinement, BalanceContinuation]:
    """The periodic settings, the step refinement (on the stiffness observable) and the
    flow-balance continuation (:func:`flow_imbalance`, :data:`BALANCE_ROUNDS`,
    :data:`BALANCE_TIGHTENING`) of the model's settled ``solver`` options section."""
    return (PeriodicOptions.from_options(solver),
            StepRefinement.from_options(O_STIFFNESS, solver),
            BalanceContinuation.from_options(flow_imbalance, solver, BALANCE_ROUNDS,
                                             BALANCE_TIGHTENING))


def cycle_outputs(observed: np.ndarray) -> dict[str, np.ndarray]:
    """The ten outputs (and a few extras) from the observables of the final beat.

    Stroke volumes max V − min V (mL); aortic and PA pressures: mean, systolic (max) and
    diastolic (min) (mmHg); mean shunt gradient = mean(P_origin − P_descending aorta)
    (mmHg); Qp:Qs = mean flow through the lungs' distal resistances over mean flow through
    the systemic beds' distal resistances (1).
    """
    q_p = co.cycle_mean(observed, O_Q_P)
    q_s = co.cycle_mean(observed, O_Q_S)
    return {
        "rv_stroke_volume": co.stroke_volume(observed, O_V_RV),
        "lv_stroke_volume": co.stroke_volume(observed, O_V_LV),
        "mean_aortic_pressure": co.cycle_mean(observed, O_P_AO),
        "mean_pa_pressure": co.cycle_mean(observed, O_P_PA),
        "mean_shunt_gradient": co.cycle_mean(observed, O_DP_SHUNT),
        "pa_diastolic_pressure": co.cycle_min(observed, O_P_PA),
        "pa_systolic_pressure": co.cycle_max(observed, O_P_PA),
        "aortic_systolic_pressure": co.cycle_max(observed, O_P_AO),
        "aortic_diastolic_pressure": co.cycle_min(observed, O_P_AO),
        "qp_qs_ratio": q_p / q_s,
        "pulmonary_flow_ml_s": q_p,
        "systemic_flow_ml_s": q_s,
        "mean_shunt_flow_ml_s": co.cycle_mean(observed, O_Q_SHUNT),
        "lv_end_diastolic_volume_ml": co.end_diastolic_volume(observed, O_V_LV),
        "rv_end_diastolic_volume_ml": co.end_diastolic_volume(observed, O_V_RV),
        "max_stiffness_per_s": co.cycle_max(observed, O_STIFFNESS),
    }


#: The model's declared outputs (those of the shipped config/models/pah.yaml); the rest of
#: :func:`cycle_outputs` are kept as extra columns.
OUTPUT_NAMES: tuple[str, ...] = tuple(o.name for o in shipped_space("pah").outputs)


def too_stiff_reason(
    stiffness_step: float, steps: int, period_s: float, stiffness_limit: float,
    base_steps: int,
) -> str:
    """Why a sample is ``too_stiff``: its fastest time constant and the step it would need.

    ``stiffness_step``: rate times step at ``steps`` RK4 steps per beat of ``period_s`` s;
    the step must be at most ``stiffness_limit`` time constants, and the refinement
    doubles ``base_steps`` until it is.
    """
    rate_per_s = stiffness_step * steps / period_s
    tau_ms = 1e3 / rate_per_s
    needed = period_s * rate_per_s / stiffness_limit
    doublings = max(int(np.ceil(np.log2(needed / base_steps))), 0)
    return (
        f"too stiff for the step cap: fastest valve-coupled time constant {tau_ms:.3g} ms "
        f"needs a step of at most {stiffness_limit * tau_ms:.3g} ms ({stiffness_limit:g} "
        f"time constants), i.e. {base_steps * 2 ** doublings} steps per beat; "
        f"max_steps_per_cycle allowed {steps} (step {1e3 * period_s / steps:.3g} ms, "
        f"rate x step {stiffness_step:.3g})"
    )


class PahModel(Model):
    """Model 2: PAH with a Potts shunt; variants ``post`` (shunt open) and ``pre`` (none).

    Options (config/models/pah.yaml ``options``, settled by
    :func:`metacirc.models.load_model`): ``shunt_origin`` (``left_pa`` or ``main_pa``) and
    the ``solver`` section: the periodic-solver settings (``max_cycles``, ``tolerance``,
    ``steps_per_cycle``, ``samples_per_cycle``, ``acceleration_window``,
    ``warmup_cycles``), the step refinement's ``stiffness_limit`` and
    ``max_steps_per_cycle`` and the flow balance's ``flow_balance_tolerance`` (see
    :meth:`solve`).
    """

    name = "pah"
    variants = variants_of("pah")  # ("post", "pre"), declared on its catalog line

    def __init__(self, space, variant: str | None = None) -> None:
        super().__init__(space, variant)
        #: The settled options (every key, every value checked, by load_model); the file's
        #: inputs and outputs were checked against the shipped config/models/pah.yaml.
        self.settings = space.options
        self.solver_options, self.refinement, self.balance = solver_settings(
            self.settings["solver"])

    def solve(self, values: dict[str, np.ndarray]) -> RefinedSolution:
        """Periodic solution of a batch of full input dicts (every name of
        :data:`INPUT_NAMES`, (B,) arrays in their yaml units), refining the RK4 step per
        sample where needed (:func:`metacirc.models.solver.solve_refined`, with this
        model's stiffness observable and flow balance); the solution holds the batch's
        parameter rows and initial states.

        The single-fibre chambers are stiff while they contract against an open valve (the
        series elastic element makes ∂p/∂V tens of mmHg/mL), and how stiff depends on the
        sample. Every sample is first solved with ``steps_per_cycle`` steps per beat; a
        sample that comes out non-finite, unconverged, or with ``stiffness_step`` above
        ``stiffness_limit`` (RK4 is stable up to 2.79 on the real axis; the estimate is an
        upper bound of the true rate, so the limit is set from accuracy tests) is solved
        again with twice the steps, up to ``max_steps_per_cycle``; one still above the
        limit there is flagged ``too_stiff``.

        Flow balance: the solver's periodic test bounds each state's drift over the final
        beat by ``tolerance`` of its own scale, but the beat's mean flows (Qp:Qs) rest on
        the drift of seven volumes together, measured against the stroke volume, so Qp:Qs
        can miss by a few times the tolerance. A converged sample whose
        :func:`flow_imbalance` exceeds ``flow_balance_tolerance`` (dimensionless; null: no
        test) is therefore continued from the start of its final beat with the state
        tolerance divided by :data:`BALANCE_TIGHTENING`, up to :data:`BALANCE_ROUNDS`
        times (each continuation runs at most ``max_cycles`` beats); ``balanced`` says
        whether it got there. (The settings: the ``solver`` options section.) Each
        sample's result depends on its own inputs only, so the batch composition does not
        matter.
        """
        params, y0 = prepare_batch(values, self.variant, str(self.settings["shunt_origin"]))
        return solve_refined(pah_rhs, pah_observe, N_OBSERVED, y0, params, params[:, PERIOD],
                             self.solver_options, self.refinement, self.balance)

    def _status(self, solution: RefinedSolution, i: int) -> tuple[str, str]:
        """Status and reason of sample ``i``: non-finite, too stiff, no periodic state,
        unbalanced mean flows, in that order of precedence, else ``ok``."""
        cycles, steps = solution.cycles[i], solution.steps_per_cycle[i]
        if not solution.finite[i]:
            return NON_FINITE, (f"non-finite state or observable in beat {cycles} "
                                f"({steps} steps per beat)")
        if solution.too_stiff[i]:
            return TOO_STIFF, too_stiff_reason(
                solution.stiffness_step[i], int(steps), solution.params[i, PERIOD],
                self.refinement.limit, self.solver_options.steps_per_cycle)
        if not solution.converged[i]:
            return NOT_CONVERGED, (f"no periodic state after {cycles} beats (residual "
                                   f"{solution.residual[i]:.3g} > tolerance "
                                   f"{solution.state_tolerance[i]:g})")
        if not solution.balanced[i]:
            return NOT_CONVERGED, (
                f"mean flows of the final beat do not balance after {cycles} beats: "
                f"(Q_p + Q_shunt - Q_s)/Q_s = {solution.imbalance[i]:.3g}, beyond "
                f"flow_balance_tolerance {float(self.balance.tolerance):g} (state "
                f"tolerance down to {solution.state_tolerance[i]:g})")
        return OK, ""

    def _simulate(self, values: dict[str, np.ndarray]) -> SimulationResult:
        solution = self.solve(values)
        n = solution.cycles.shape[0]
        status, reason = ok_status(n)
        for i in range(n):
            status[i], reason[i] = self._status(solution, i)
        outputs = cycle_outputs(solution.observed)
        declared = {k: outputs[k] for k in OUTPUT_NAMES}
        # physiological extras of a failed sample come from an unconverged beat: blank them
        failed = status != OK
        extras = {k: np.where(failed, np.nan, v) for k, v in outputs.items() if k not in declared}
        extras["cycles"] = solution.cycles.astype(float)
        extras["steps_per_cycle"] = solution.steps_per_cycle.astype(float)
        extras["stiffness_step"] = solution.stiffness_step
        extras["flow_imbalance"] = solution.imbalance
        return SimulationResult(outputs=declared, status=status, reason=reason, extras=extras)

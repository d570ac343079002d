"""Model 1: portal pressure after partial hepatectomy.

The paper names the model's inputs and outputs but publishes no equations (its sources,
Audebert 2017 and Golse 2021, are not at hand with their appendices): the model is
rebuilt here from public component formulations, its uncertain choices named options of
``config/models/liver.yaml``, which also holds the adult defaults and input ranges.

Closed loop of ten volumes (mL)::

    LA -mitral-> LV -aortic-> systemic arteries (C_ar)
        arteries -R_HA-> portal node (C_pv)    [hepatic artery]
        arteries -R_dig-> portal node          [digestive organs: the portal vein flow]
        arteries -R_rem-> systemic veins (C_sv) [remaining circulation]
        portal node -liver (R_L || R_R)-> vena cava (C_vc)
        systemic veins -R_ven-> vena cava
    vena cava -R_vc-> RA -tricuspid-> RV -pulmonary-> pulmonary arteries (C_pa)
        -R_pa-> pulmonary veins (C_pvn) -R_pvn-> LA

Chambers are time-varying elastances (:mod:`.components.elastance`), valves smooth diodes
(:mod:`.components.valves`), vessels linear compliances with zero unstressed volume (their
volume states are stressed volumes) and linear resistances.

Per sample:

1. Resistances from the six targets (mean steady-state relations of the resistive network:
   what the paper's "targets used to derive resistances" means):
   R_HA = (MAP_m − P_PV,m)/Q_HA,m, R_dig = (MAP_m − P_PV,m)/Q_PV,m,
   R_liv = (P_PV,m − P_VC,m)/(Q_HA,m + Q_PV,m), R_rem = (MAP_m − P_sv)/Q_rem with
   Q_rem = CO_m − Q_HA,m − Q_PV,m and P_sv = P_VC,m + R_ven·Q_rem; hemi-livers in parallel
   with conductance proportional to lobe volume, R_L = R_liv (V_L + V_R)/V_L,
   R_R = R_liv (V_L + V_R)/V_R. At CO = CO_m and P_VC = P_VC,m every target is then met
   exactly.
2. Calibration (pre-operative, option ``calibration.mode``), folded into the solver's
   accelerated periodic fixed point (:class:`~metacirc.models.solver.MeanCalibration`
   with two channels):

   - the stressed blood volume so that the periodic cardiac output equals CO_m, and
   - the intrathoracic pressure P_th (a state, constant over the beat) so that the mean
     vena cava pressure equals P_VC,m. P_th is added to the pressures of the four
     chambers and the pulmonary arteries and veins: the heart and lungs sit in the
     thorax, whose mean pressure is about −4 mmHg in spontaneous breathing and +2 to +10
     mmHg under positive-pressure ventilation with PEEP, as in hepatectomy under general
     anaesthesia. It is not a sampled input and it moves the one thing the heart alone
     fixes, the absolute level of the venous pressures: raising P_th by ΔP and every
     extrathoracic vessel's volume by C·ΔP raises every pressure by ΔP and changes no
     flow (exactly, for a rigid liver), so the two calibrations barely interact and all
     six targets hold. The alternatives named in the issue were weighed: a calibrated
     vena-cava-to-atrium resistance can only raise P_VC above the atrium (it fails for
     every target below the heart's own filling pressure, about half of the design), and
     a venous tone moves volume that the blood-volume calibration already sets.
   - A sample whose P_th falls outside ``intrathoracic_pressure_range_mmhg`` (default
     [−10, 15] mmHg) is ``calibration_failed``, with the vena cava pressure it would miss
     by at the nearest bound; one whose targets the solver cannot meet at all is too, with
     the target missed and by how much.

   ``mode: cardiac_output`` keeps the one-quantity calibration (the paper's "achieved"
   P_VC): P_th stays at ``intrathoracic_pressure_mmhg`` and P_VC is the heart's.
3. Resection (option ``resection``): right hepatectomy leaves R_L, left leaves R_R, a
   fraction f gives R_liv/(1 − f). The loop is re-simulated from the pre-operative periodic
   state at the same blood volume and intrathoracic pressure to its new periodic state.

The twelve outputs are post-operative; their pre-operative values are kept as extras named
``pre_<output>``, with the calibrated stressed volume and intrathoracic pressure, the liver
resistances and the beats each stage took (:data:`EXTRA_NAMES`).

Numerics (:mod:`.solver`): RK4 at 200 steps per beat, 400 or more for a sample whose
fastest time constant is short (:func:`fastest_time_constant`); Anderson-accelerated
periodic state, the calibration folded into the accelerated map. The cardiac output is
read as the mean outflow of the systemic arteries, equal to the mean aortic-valve flow over
a periodic beat and free of the valve flow's sharp edges. Per run (calibration and
resection) about 19.5 beats; the tests hold every output to 0.5 % of scipy's Radau.

The right-hand side is what a run costs (4 evaluations per step, 200–400 steps per beat),
so it is written for speed without changing the equations (outputs agree with the plain
formulation to about 1e-11, relative):

- the four chamber elastances depend on time alone: they are the model's drive
  (:data:`DRIVE`), tabulated by the solver once per sample over a beat instead of four
  cosines per evaluation (:class:`~metacirc.models.solver.Drive`; the solves use
  :func:`liver_rhs_driven`, while :func:`liver_rhs` computes them itself for callers
  outside the solver, such as a scipy reference);
- the valves use :func:`~metacirc.models.components.valves.valve_flow_from_constants`, the
  same law with a power series in place of the arctangent and the exponential away from
  the switch, its constants kept in the parameter row (``P_VALVE``);
- the helpers are inlined and take scalars or tuples where an array would make numba count
  references (atomic operations) on every evaluation.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from metacirc.models import cycle_outputs as co
from metacirc.models.base import (
    CALIBRATION_FAILED,
    CONSTRAINT_VIOLATED,
    NON_FINITE,
    NOT_CONVERGED,
    OK,
    Model,
    SimulationResult,
    ok_status,
)
from metacirc.models.catalog import shipped_space
from metacirc.models.components.elastance import activation
from metacirc.models.components.valves import (
    VALVE_N_CONSTANTS,
    valve_constants,
    valve_constants_at,
    valve_flow_from_constants,
)
from metacirc.models.components.vessels import distensible_conductance
from metacirc.models.jit import numba
from metacirc.models.solver import (
    Drive,
    MeanCalibration,
    PeriodicOptions,
    PeriodicSolution,
    drive_function,
    model_function,
    solve_periodic,
    steps_for_time_constant,
)

# State vector: volumes in mL (chambers total volume, vessels stressed volume), then the
# intrathoracic pressure (mmHg), constant over a beat: a state so that the calibration can
# move it inside the solver's accelerated fixed point.
LA, LV, RA, RV, AR, PV, SV, VC, PA, PVN, TH = range(11)
N_STATES = 11
VOLUME_STATES = slice(LA, PVN + 1)
STATE_NAMES = (
    "left_atrium", "left_ventricle", "right_atrium", "right_ventricle", "systemic_arteries",
    "portal_node", "systemic_veins", "vena_cava", "pulmonary_arteries", "pulmonary_veins",
    "intrathoracic_pressure",
)
#: Compartments outside the thorax (their pressures are relative to the atmosphere).
EXTRATHORACIC = (AR, PV, SV, VC)
CHAMBERS = ("la", "lv", "ra", "rv")

# Parameter row of a sample, laid out by name: PARAMETER_ROW lists its slots in order, ROW
# maps a name to its index, and the P_* constants are ROW's entries (module-level ints, which
# numba compiles in as constants). After the period and the four chambers' blocks come the
# compliances, resistances, valve settings and liver distensibility; then, derived for speed
# (set by build_parameters / set_liver_resistance), the vessels' elastances 1/C (mmHg/mL)
# and conductances 1/R (mL/s/mmHg), the valves' constants (components.valves.
# valve_constants) and the drive's slots: the four chamber elastances (mmHg/mL) at the time
# of the current call, written by the solver.

#: A chamber's block: elastances E_A, E_B (mmHg/mL), onset, T_C, T_R (s), V0 (mL).
CHAMBER_SLOTS = ("active_elastance", "passive_elastance", "onset_s", "contraction_s",
                 "relaxation_s", "v0_ml")
#: Compliant vessels: compliances ``c_*`` (mL/mmHg) and elastances ``e_*`` (mmHg/mL).
COMPLIANT_VESSELS = ("ar", "pv", "sv", "vc", "pa", "pvn")
#: Resistances ``r_*`` (mmHg·s/mL) of the row.
RESISTIVE_VESSELS = ("ha", "dig", "liver", "rem", "ven", "vc", "pa", "pvn")
#: Conductances ``g_*`` (mL/s/mmHg): the resistances' and the splanchnic bed's (HA ∥ DIG).
CONDUCTIVE_VESSELS = ("ha", "dig", "splanchnic", "liver", "rem", "ven", "vc", "pa", "pvn")

#: The parameter row's slots, in order.
PARAMETER_ROW: tuple[str, ...] = (
    "period_s",
    *(f"{chamber}_{slot}" for chamber in CHAMBERS for slot in CHAMBER_SLOTS),
    *(f"c_{vessel}" for vessel in COMPLIANT_VESSELS),
    *(f"r_{vessel}" for vessel in RESISTIVE_VESSELS),
    "log10_r_min", "log10_r_max", "steepness_per_mmhg",
    "liver_distensibility_per_mmhg", "portal_reference_pressure_mmhg",
    *(f"e_{vessel}" for vessel in COMPLIANT_VESSELS),
    *(f"g_{vessel}" for vessel in CONDUCTIVE_VESSELS),
    *(f"valve_constant_{k}" for k in range(VALVE_N_CONSTANTS)),
    *(f"{chamber}_elastance_now" for chamber in CHAMBERS),
)
#: Index of each slot of the parameter row, by name.
ROW: dict[str, int] = {name: index for index, name in enumerate(PARAMETER_ROW)}
N_PARAMS = len(PARAMETER_ROW)

P_PERIOD = ROW["period_s"]
#: First slot of each chamber's block (LA, LV, RA, RV), and the offsets within a block.
P_LA, P_LV, P_RA, P_RV = (ROW[f"{chamber}_active_elastance"] for chamber in CHAMBERS)
P_CHAMBERS = (P_LA, P_LV, P_RA, P_RV)
CH_ACTIVE = CHAMBER_SLOTS.index("active_elastance")
CH_PASSIVE = CHAMBER_SLOTS.index("passive_elastance")
CH_ONSET = CHAMBER_SLOTS.index("onset_s")
CH_CONTRACTION = CHAMBER_SLOTS.index("contraction_s")
CH_RELAXATION = CHAMBER_SLOTS.index("relaxation_s")
CH_V0 = CHAMBER_SLOTS.index("v0_ml")
P_C_AR, P_C_PV, P_C_SV, P_C_VC, P_C_PA, P_C_PVN = (
    ROW[f"c_{vessel}"] for vessel in COMPLIANT_VESSELS)
P_R_HA, P_R_DIG, P_R_LIVER, P_R_REM, P_R_VEN, P_R_VC, P_R_PA, P_R_PVN = (
    ROW[f"r_{vessel}"] for vessel in RESISTIVE_VESSELS)
P_LOG_RMIN = ROW["log10_r_min"]
P_LOG_RMAX = ROW["log10_r_max"]
P_STEEPNESS = ROW["steepness_per_mmhg"]
P_DISTENSIBILITY = ROW["liver_distensibility_per_mmhg"]
P_PORTAL_REF = ROW["portal_reference_pressure_mmhg"]
P_E_AR, P_E_PV, P_E_SV, P_E_VC, P_E_PA, P_E_PVN = (
    ROW[f"e_{vessel}"] for vessel in COMPLIANT_VESSELS)
P_G_HA, P_G_DIG, P_G_SPLANCHNIC, P_G_LIVER, P_G_REM, P_G_VEN, P_G_VC, P_G_PA, P_G_PVN = (
    ROW[f"g_{vessel}"] for vessel in CONDUCTIVE_VESSELS)
P_VALVE = ROW["valve_constant_0"]
P_ELASTANCE = ROW["la_elastance_now"]

# Observed channels.
(O_P_LA, O_P_LV, O_P_RA, O_P_RV, O_P_AR, O_P_PV, O_P_SV, O_P_VC, O_P_PA, O_P_PVN,
 O_Q_AV, O_Q_HA, O_Q_DIG, O_Q_LIVER, O_V_LA, O_V_LV, O_V_RA, O_V_RV, O_Q_ARTERIAL) = range(19)
N_OBSERVED = 19

#: The twelve outputs, those of the shipped config/models/liver.yaml (a study's own file
#: must have the same, checked when it is read).
OUTPUT_NAMES: tuple[str, ...] = tuple(o.name for o in shipped_space("liver").outputs)

#: L/min to mL/s.
ML_S_PER_L_MIN = 1000.0 / 60.0

#: Extra columns besides the ``pre_<output>`` ones.
EXTRA_NAMES = (
    "stressed_blood_volume_ml", "intrathoracic_pressure_mmhg", "pre_cycles", "post_cycles",
    "pre_liver_resistance_mmhg_s_per_ml", "post_liver_resistance_mmhg_s_per_ml",
)


@numba.njit(cache=True, inline="always")
def _same_timing(p, a, b):
    """Whether the chambers whose blocks start at slots ``a`` and ``b`` share onset,
    contraction and relaxation times."""
    return (p[a + CH_ONSET] == p[b + CH_ONSET] and p[a + CH_CONTRACTION] == p[b + CH_CONTRACTION]
            and p[a + CH_RELAXATION] == p[b + CH_RELAXATION])


@numba.njit(cache=True, inline="always")
def _activation_of(t, period, p, base):
    """Activation (0 to 1) at time ``t`` (s) of the chamber whose block starts at ``base``."""
    return activation(t, period, p[base + CH_ONSET], p[base + CH_CONTRACTION],
                      p[base + CH_RELAXATION])


@numba.njit(cache=True, inline="always")
def _elastance_of(p, base, act):
    """Elastance E_B + E_A·act (mmHg/mL) of the chamber whose block starts at ``base``."""
    return p[base + CH_PASSIVE] + p[base + CH_ACTIVE] * act


@numba.njit(cache=True, inline="always")
def _elastances(t, p):
    """Elastances (mmHg/mL) of LA, LV, RA, RV at time ``t`` (s), as a tuple.

    The right chambers reuse the left chambers' activation when their timings are equal
    (the default), which saves half of the cosines.
    """
    period = p[P_PERIOD]
    act_la = _activation_of(t, period, p, P_LA)
    act_lv = _activation_of(t, period, p, P_LV)
    act_ra = act_la if _same_timing(p, P_LA, P_RA) else _activation_of(t, period, p, P_RA)
    act_rv = act_lv if _same_timing(p, P_LV, P_RV) else _activation_of(t, period, p, P_RV)
    return (_elastance_of(p, P_LA, act_la), _elastance_of(p, P_LV, act_lv),
            _elastance_of(p, P_RA, act_ra), _elastance_of(p, P_RV, act_rv))


@drive_function
def liver_drive(t, p, out):
    """The four chamber elastances (mmHg/mL) at time ``t`` (s): the model's drive.

    The solver tabulates them once per sample over a beat and writes them into
    ``p[P_ELASTANCE : P_ELASTANCE + 4]`` before each call of :func:`liver_rhs_driven` and
    :func:`liver_observe_driven` (:data:`DRIVE`).
    """
    out[0], out[1], out[2], out[3] = _elastances(t, p)


@numba.njit(cache=True, inline="always")
def _chamber_pressures(y, p, e_la, e_lv, e_ra, e_rv):
    """Pressures (mmHg, against the atmosphere) of LA, LV, RA, RV, as a tuple.

    Transmural pressure E·(V − V0) at the elastances ``e_*`` (mmHg/mL) plus the
    intrathoracic pressure ``y[TH]``.
    """
    thorax = y[TH]
    return (
        e_la * (y[LA] - p[P_LA + CH_V0]) + thorax,
        e_lv * (y[LV] - p[P_LV + CH_V0]) + thorax,
        e_ra * (y[RA] - p[P_RA + CH_V0]) + thorax,
        e_rv * (y[RV] - p[P_RV + CH_V0]) + thorax,
    )


@numba.njit(cache=True, inline="always")
def _liver_conductance(pressure_pv, conductance, pressure_ref, distensibility):
    """Conductance of the (remaining) liver, mL/s/mmHg, at portal pressure ``pressure_pv``.

    ``conductance`` (mL/s/mmHg) unless the distensibility κ (1/mmHg) is set: then the
    sinusoidal bed is a distensible tube, R = R_ref·(V_ref/V)² with
    V/V_ref = 1 + κ·(P_PV − P_ref), P_ref (``pressure_ref``, mmHg) the pre-operative
    target portal pressure. Written without a branch (with κ = 0 the law gives
    ``conductance`` exactly) and on scalars, so that inlined it adds no reference counting
    to the right-hand side.
    """
    return distensible_conductance(pressure_pv, conductance, pressure_ref, 1.0, distensibility)


@numba.njit(cache=True, inline="always")
def _volume_rates(y, p, e_la, e_lv, e_ra, e_rv, dydt):
    """Volume rates (mL/s) at the chamber elastances ``e_*`` (mmHg/mL); see the module doc."""
    pressure_la, pressure_lv, pressure_ra, pressure_rv = _chamber_pressures(
        y, p, e_la, e_lv, e_ra, e_rv)
    pressure_ar = y[AR] * p[P_E_AR]
    pressure_pv = y[PV] * p[P_E_PV]
    pressure_sv = y[SV] * p[P_E_SV]
    pressure_vc = y[VC] * p[P_E_VC]
    pressure_pa = y[PA] * p[P_E_PA] + y[TH]
    pressure_pvn = y[PVN] * p[P_E_PVN] + y[TH]
    valve = valve_constants_at(p, P_VALVE)
    q_mitral = valve_flow_from_constants(pressure_la, pressure_lv, valve)
    q_aortic = valve_flow_from_constants(pressure_lv, pressure_ar, valve)
    q_tricuspid = valve_flow_from_constants(pressure_ra, pressure_rv, valve)
    q_pulmonary = valve_flow_from_constants(pressure_rv, pressure_pa, valve)
    q_splanchnic = (pressure_ar - pressure_pv) * p[P_G_SPLANCHNIC]
    q_liver = (pressure_pv - pressure_vc) * _liver_conductance(
        pressure_pv, p[P_G_LIVER], p[P_PORTAL_REF], p[P_DISTENSIBILITY])
    q_remaining = (pressure_ar - pressure_sv) * p[P_G_REM]
    q_veins = (pressure_sv - pressure_vc) * p[P_G_VEN]
    q_cava = (pressure_vc - pressure_ra) * p[P_G_VC]
    q_lung_arteries = (pressure_pa - pressure_pvn) * p[P_G_PA]
    q_lung_veins = (pressure_pvn - pressure_la) * p[P_G_PVN]
    dydt[LA] = q_lung_veins - q_mitral
    dydt[LV] = q_mitral - q_aortic
    dydt[RA] = q_cava - q_tricuspid
    dydt[RV] = q_tricuspid - q_pulmonary
    dydt[AR] = q_aortic - q_splanchnic - q_remaining
    dydt[PV] = q_splanchnic - q_liver
    dydt[SV] = q_remaining - q_veins
    dydt[VC] = q_liver + q_veins - q_cava
    dydt[PA] = q_pulmonary - q_lung_arteries
    dydt[PVN] = q_lung_arteries - q_lung_veins
    dydt[TH] = 0.0


@numba.njit(cache=True, inline="always")
def _observables(y, p, e_la, e_lv, e_ra, e_rv, out):
    """Observables (see :func:`liver_observe`) at the chamber elastances ``e_*``."""
    out[O_P_LA], out[O_P_LV], out[O_P_RA], out[O_P_RV] = _chamber_pressures(
        y, p, e_la, e_lv, e_ra, e_rv)
    out[O_P_AR] = y[AR] * p[P_E_AR]
    out[O_P_PV] = y[PV] * p[P_E_PV]
    out[O_P_SV] = y[SV] * p[P_E_SV]
    out[O_P_VC] = y[VC] * p[P_E_VC]
    out[O_P_PA] = y[PA] * p[P_E_PA] + y[TH]
    out[O_P_PVN] = y[PVN] * p[P_E_PVN] + y[TH]
    out[O_Q_AV] = valve_flow_from_constants(out[O_P_LV], out[O_P_AR],
                                            valve_constants_at(p, P_VALVE))
    out[O_Q_HA] = (out[O_P_AR] - out[O_P_PV]) * p[P_G_HA]
    out[O_Q_DIG] = (out[O_P_AR] - out[O_P_PV]) * p[P_G_DIG]
    out[O_Q_LIVER] = (out[O_P_PV] - out[O_P_VC]) * _liver_conductance(
        out[O_P_PV], p[P_G_LIVER], p[P_PORTAL_REF], p[P_DISTENSIBILITY])
    out[O_V_LA] = y[LA]
    out[O_V_LV] = y[LV]
    out[O_V_RA] = y[RA]
    out[O_V_RV] = y[RV]
    out[O_Q_ARTERIAL] = out[O_Q_HA] + out[O_Q_DIG] + (out[O_P_AR] - out[O_P_SV]) * p[P_G_REM]


@model_function
def liver_rhs(t, y, p, dydt):
    """Volume rates (mL/s) of the ten compartments at time ``t`` (s); see the module doc.

    Self-contained (the elastances computed from ``t``), for callers outside the solver
    such as a scipy reference; the model's solves use :func:`liver_rhs_driven`.
    """
    e_la, e_lv, e_ra, e_rv = _elastances(t, p)
    _volume_rates(y, p, e_la, e_lv, e_ra, e_rv, dydt)


@model_function
def liver_rhs_driven(t, y, p, dydt):
    """:func:`liver_rhs` with the elastances read from ``p[P_ELASTANCE:]`` (:data:`DRIVE`)."""
    _volume_rates(y, p, p[P_ELASTANCE], p[P_ELASTANCE + 1], p[P_ELASTANCE + 2],
                  p[P_ELASTANCE + 3], dydt)


@model_function
def liver_observe(t, y, p, out):
    """Pressures (mmHg), flows (mL/s) and chamber volumes (mL) at time ``t`` (s).

    ``O_Q_ARTERIAL`` is the total outflow of the systemic arteries. Over a periodic beat its
    mean equals the mean aortic-valve flow (the arterial volume returns to its start), and
    being smooth it is averaged exactly on the output grid, where the valve flow's sharp
    opening and closing cost about 0.1 % at 200 points: the cardiac output is read from it.
    Self-contained, like :func:`liver_rhs`.
    """
    e_la, e_lv, e_ra, e_rv = _elastances(t, p)
    _observables(y, p, e_la, e_lv, e_ra, e_rv, out)


@model_function
def liver_observe_driven(t, y, p, out):
    """:func:`liver_observe` with the elastances read from ``p[P_ELASTANCE:]``."""
    _observables(y, p, p[P_ELASTANCE], p[P_ELASTANCE + 1], p[P_ELASTANCE + 2],
                 p[P_ELASTANCE + 3], out)


#: The chamber elastances, tabulated by the solver once per sample (see :class:`Drive`).
DRIVE = Drive(liver_drive, P_ELASTANCE, 4)


def resected_liver_resistance(
    r_liver: np.ndarray, left_volume_ml: np.ndarray, right_volume_ml: np.ndarray,
    resection: str | float,
) -> np.ndarray:
    """Resistance (mmHg·s/mL) of the liver left after ``resection``.

    ``"right"`` (right hepatectomy) leaves the left lobe, R_L = R_liv (V_L + V_R)/V_L;
    ``"left"`` leaves R_R = R_liv (V_L + V_R)/V_R; a number f in (0, 1) removes that
    fraction of the liver's conductance, R_liv/(1 − f).
    """
    total = left_volume_ml + right_volume_ml
    if resection == "right":
        return r_liver * total / left_volume_ml
    if resection == "left":
        return r_liver * total / right_volume_ml
    if isinstance(resection, bool) or not isinstance(resection, (int, float)):
        raise ValueError(
            f"liver option resection must be 'right', 'left' or a fraction in (0, 1), "
            f"got {resection!r}"
        )
    if not 0.0 < float(resection) < 1.0:
        raise ValueError(f"liver option resection: a fraction must lie in (0, 1), got {resection}")
    return r_liver / (1.0 - float(resection))


def target_resistances(values: dict[str, np.ndarray], r_veins: float) -> dict[str, np.ndarray]:
    """Peripheral resistances (mmHg·s/mL) derived from the six targets (step 1 of the module
    docstring)."""
    q_ha = values["target_hepatic_artery_flow"] * ML_S_PER_L_MIN
    q_pv = values["target_portal_vein_flow"] * ML_S_PER_L_MIN
    q_remaining = values["target_cardiac_output"] * ML_S_PER_L_MIN - q_ha - q_pv
    p_ar = values["target_mean_arterial_pressure"]
    p_pv = values["target_portal_pressure"]
    p_vc = values["target_vena_cava_pressure"]
    p_sv = p_vc + r_veins * q_remaining
    with np.errstate(divide="ignore", invalid="ignore"):
        return {
            "hepatic_artery": (p_ar - p_pv) / q_ha,
            "digestive": (p_ar - p_pv) / q_pv,
            "liver": (p_pv - p_vc) / (q_ha + q_pv),
            "remaining": (p_ar - p_sv) / q_remaining,
            "systemic_vein_pressure": p_sv,
            "remaining_flow": q_remaining,
        }


def constraint_reasons(values: dict[str, np.ndarray], r_veins: float) -> np.ndarray:
    """Per sample, why its targets are inconsistent ("" when they are consistent)."""
    n = len(values["heart_rate"])
    reasons = np.full(n, "", dtype=object)
    p_ar = values["target_mean_arterial_pressure"]
    p_pv = values["target_portal_pressure"]
    p_vc = values["target_vena_cava_pressure"]
    co_m = values["target_cardiac_output"]
    liver_flow = values["target_hepatic_artery_flow"] + values["target_portal_vein_flow"]
    q_remaining = (co_m - liver_flow) * ML_S_PER_L_MIN
    p_sv = p_vc + r_veins * q_remaining
    checks = (
        (~(p_ar > p_pv), "target MAP {a:.4g} mmHg must exceed target portal pressure {b:.4g} mmHg",
         p_ar, p_pv),
        (~(p_pv > p_vc),
         "target portal pressure {a:.4g} mmHg must exceed target vena cava pressure {b:.4g} mmHg",
         p_pv, p_vc),
        (~(liver_flow < co_m),
         "target hepatic artery + portal vein flow {a:.4g} L/min must be below target CO "
         "{b:.4g} L/min", liver_flow, co_m),
        (~(p_ar > p_sv),
         "target MAP {a:.4g} mmHg must exceed the systemic venous pressure {b:.4g} mmHg it "
         "implies", p_ar, p_sv),
    )
    for bad, text, a, b in checks:
        for i in np.flatnonzero(bad & (reasons == "")):
            reasons[i] = text.format(a=a[i], b=b[i])
    return reasons


def build_parameters(
    values: dict[str, np.ndarray], settings: dict[str, Any], r_liver: np.ndarray,
    resistances: dict[str, np.ndarray],
) -> np.ndarray:
    """Parameter rows (B, N_PARAMS) for :func:`liver_rhs` with liver resistance ``r_liver``."""
    n = len(values["heart_rate"])
    p = np.empty((n, N_PARAMS))
    period = 60.0 / values["heart_rate"]
    p[:, P_PERIOD] = period
    for chamber, base in zip(CHAMBERS, P_CHAMBERS, strict=True):
        timing = settings["chambers"][chamber]
        p[:, base + CH_ACTIVE] = values[f"{chamber}_active_elastance"]
        p[:, base + CH_PASSIVE] = values[f"{chamber}_passive_elastance"]
        p[:, base + CH_ONSET] = timing["onset"] * period
        p[:, base + CH_CONTRACTION] = timing["t_contraction"] * period
        p[:, base + CH_RELAXATION] = timing["t_relaxation"] * period
        p[:, base + CH_V0] = timing["v0_ml"]
    comp = settings["compliances_ml_per_mmhg"]
    res = settings["resistances_mmhg_s_per_ml"]
    p[:, P_C_AR] = comp["systemic_arteries"]
    p[:, P_C_PV] = comp["portal"]
    p[:, P_C_SV] = comp["systemic_veins"]
    p[:, P_C_VC] = values["vena_cava_compliance"]
    p[:, P_C_PA] = comp["pulmonary_arteries"]
    p[:, P_C_PVN] = comp["pulmonary_veins"]
    p[:, P_R_HA] = resistances["hepatic_artery"]
    p[:, P_R_DIG] = resistances["digestive"]
    p[:, P_R_REM] = resistances["remaining"]
    p[:, P_R_VEN] = res["systemic_veins"]
    p[:, P_R_VC] = res["vena_cava"]
    p[:, P_R_PA] = res["pulmonary_arteries"]
    p[:, P_R_PVN] = res["pulmonary_veins"]
    valves = settings["valves"]
    p[:, P_LOG_RMIN] = math.log10(valves["r_min"])
    p[:, P_LOG_RMAX] = math.log10(valves["r_max"])
    p[:, P_STEEPNESS] = valves["steepness_per_mmhg"]
    p[:, P_DISTENSIBILITY] = settings["liver_distensibility_per_mmhg"]
    p[:, P_PORTAL_REF] = values["target_portal_pressure"]
    for e, c in ((P_E_AR, P_C_AR), (P_E_PV, P_C_PV), (P_E_SV, P_C_SV), (P_E_VC, P_C_VC),
                 (P_E_PA, P_C_PA), (P_E_PVN, P_C_PVN)):
        p[:, e] = 1.0 / p[:, c]
    for g, r in ((P_G_HA, P_R_HA), (P_G_DIG, P_R_DIG), (P_G_REM, P_R_REM), (P_G_VEN, P_R_VEN),
                 (P_G_VC, P_R_VC), (P_G_PA, P_R_PA), (P_G_PVN, P_R_PVN)):
        p[:, g] = 1.0 / p[:, r]
    p[:, P_G_SPLANCHNIC] = p[:, P_G_HA] + p[:, P_G_DIG]
    p[:, P_VALVE:P_ELASTANCE] = valve_constants(
        math.log10(valves["r_min"]), math.log10(valves["r_max"]), valves["steepness_per_mmhg"])
    p[:, P_ELASTANCE:] = np.nan  # written by the solver before each call (DRIVE)
    set_liver_resistance(p, r_liver)
    return p


def set_liver_resistance(params: np.ndarray, r_liver: np.ndarray) -> None:
    """Set the liver resistance (mmHg·s/mL) of parameter rows, and its conductance."""
    params[:, P_R_LIVER] = r_liver
    params[:, P_G_LIVER] = 1.0 / params[:, P_R_LIVER]


def initial_state(values: dict[str, np.ndarray], params: np.ndarray,
                  thoracic_pressure: np.ndarray | None = None) -> np.ndarray:
    """State (B, 11) near the pre-operative periodic state at CO = CO_m, start of a beat.

    ``thoracic_pressure`` (B,) is the intrathoracic pressure, mmHg; by default the one that
    puts the vena cava pressure on its target (the calibration's first guess).

    The heart's filling pressures are estimated from the elastances: a ventricle ejecting
    SV = CO_m/HR against its outflow pressure ends systole at V0 + P_out/(E_A + E_B) and
    fills to EDV = that + SV, at end-diastolic pressure E_B (EDV − V0); that pressure stands
    for its atrium's mean, and the atrium's volume follows from its elastance at t = 0
    (late in its contraction). The resistive network then gives every vessel's mean
    pressure at CO = CO_m (the targets shifted by the estimated vena cava pressure minus its
    target); the arteries start at their end-diastolic pressure, estimated as the mean
    less 0.3·SV/C (a fit to converged states). These only set where the solver starts.
    """
    flow = values["target_cardiac_output"] * ML_S_PER_L_MIN
    period = params[:, P_PERIOD]
    stroke = flow * period
    vol = np.empty((len(flow), N_STATES))

    def chamber(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        base = P_CHAMBERS[k]
        act = np.array([activation(0.0, period[i], params[i, base + CH_ONSET],
                                   params[i, base + CH_CONTRACTION],
                                   params[i, base + CH_RELAXATION]) for i in range(len(flow))])
        return (params[:, base + CH_ACTIVE], params[:, base + CH_PASSIVE],
                params[:, base + CH_V0], act)

    ea_lv, eb_lv, v0_lv, _ = chamber(1)
    ea_rv, eb_rv, v0_rv, _ = chamber(3)
    ea_la, eb_la, v0_la, act_la = chamber(0)
    ea_ra, eb_ra, v0_ra, act_ra = chamber(2)
    p_ar = values["target_mean_arterial_pressure"]
    edv_lv = v0_lv + p_ar / (ea_lv + eb_lv) + stroke
    p_la = eb_lv * (edv_lv - v0_lv)
    p_pvn = p_la + flow * params[:, P_R_PVN]
    p_pa = p_pvn + flow * params[:, P_R_PA]
    edv_rv = v0_rv + p_pa / (ea_rv + eb_rv) + stroke
    p_ra = eb_rv * (edv_rv - v0_rv)  # transmural
    p_vc_transmural_heart = p_ra + flow * params[:, P_R_VC]
    if thoracic_pressure is None:
        thoracic_pressure = values["target_vena_cava_pressure"] - p_vc_transmural_heart
    p_vc = p_vc_transmural_heart + thoracic_pressure
    shift = p_vc - values["target_vena_cava_pressure"]
    vol[:, LA] = v0_la + p_la / (eb_la + ea_la * act_la)
    vol[:, LV] = edv_lv
    vol[:, RA] = v0_ra + p_ra / (eb_ra + ea_ra * act_ra)
    vol[:, RV] = edv_rv
    vol[:, AR] = (p_ar + shift) * params[:, P_C_AR] - 0.3 * stroke
    vol[:, PV] = (values["target_portal_pressure"] + shift) * params[:, P_C_PV]
    q_remaining = flow - (values["target_hepatic_artery_flow"]
                          + values["target_portal_vein_flow"]) * ML_S_PER_L_MIN
    vol[:, SV] = (p_vc + params[:, P_R_VEN] * q_remaining) * params[:, P_C_SV]
    vol[:, VC] = p_vc * params[:, P_C_VC]
    vol[:, PA] = p_pa * params[:, P_C_PA] - 0.3 * stroke
    vol[:, PVN] = p_pvn * params[:, P_C_PVN]
    vol[:, TH] = thoracic_pressure
    return vol


def stressed_volume(state: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Stressed blood volume (mL): vessel volumes plus chamber volumes above V0."""
    unloaded = sum(params[:, base + CH_V0] for base in P_CHAMBERS)
    return state[:, VOLUME_STATES].sum(axis=1) - unloaded


def state_floor(options: PeriodicOptions | None = None) -> np.ndarray:
    """Smallest scale of each state in the periodic test: the solver's floor for the
    volumes (mL), 1 mmHg for the intrathoracic pressure.

    The intrathoracic pressure is constant over a beat and may sit near zero: judged
    against 1 mmHg, the periodic tolerance (5e-5 by default) holds it to 5e-5 mmHg.
    """
    floor = np.full(N_STATES, (options or PeriodicOptions()).state_floor)
    floor[TH] = 1.0
    return floor


def calibration_for(values: dict[str, np.ndarray], params: np.ndarray,
                    settings: dict[str, Any]) -> MeanCalibration:
    """Pre-operative calibration: CO by the stressed volume, P_VC by the thoracic pressure.

    Channel 1, the cardiac output: add stressed volume, spread as each compartment's
    compliance. The first guess of d(mean aortic flow)/d(volume) (1/s) is
    HR/(2·E_B,RV·C_total): a volume spread over the total compliance C_total raises the RV
    filling pressure by ΔV/C_total, its end-diastolic volume by that over E_B,RV, and its
    stroke volume by about half of it (fit on converged states; the solver's secant model
    corrects it).

    Channel 2 (``calibration.mode: six_targets``), the vena cava pressure: raise the
    intrathoracic pressure by 1 mmHg and every extrathoracic vessel's volume by its
    compliance × 1 mmHg. Every pressure then rises by 1 mmHg and no pressure difference, so
    no flow, changes (with a rigid liver exactly; a distensible liver's resistance depends
    on the absolute portal pressure): the slope is 1 and the step leaves the cardiac output
    alone, so the two channels barely couple. With ``mode: cardiac_output`` only channel 1
    runs and the intrathoracic pressure stays at ``intrathoracic_pressure_mmhg``.
    """
    compliance = np.zeros((len(params), N_STATES))
    for k, index in enumerate((LA, LV, RA, RV)):
        compliance[:, index] = 1.0 / params[:, P_CHAMBERS[k] + CH_PASSIVE]
    for index, column in ((AR, P_C_AR), (PV, P_C_PV), (SV, P_C_SV), (VC, P_C_VC),
                          (PA, P_C_PA), (PVN, P_C_PVN)):
        compliance[:, index] = params[:, column]
    total = compliance.sum(axis=1)
    slope = 0.5 / (params[:, P_PERIOD] * params[:, P_RV + CH_PASSIVE] * total)
    cal = settings["calibration"]
    flow_target = values["target_cardiac_output"] * ML_S_PER_L_MIN
    volume_direction = compliance / total[:, None]
    volume_mask = np.zeros(N_STATES, dtype=bool)
    volume_mask[VOLUME_STATES] = True
    if cal["mode"] == "cardiac_output":
        return MeanCalibration(
            channel=O_Q_ARTERIAL, target=flow_target, direction=volume_direction, slope=slope,
            volume_states=volume_mask,
            tolerance=float(cal["tolerance"]), max_step=float(cal["max_step_ml"]),
        )
    gauge = np.zeros((len(params), N_STATES))
    gauge[:, TH] = 1.0
    for index in EXTRATHORACIC:
        gauge[:, index] = compliance[:, index]
    return MeanCalibration(
        channel=(O_Q_ARTERIAL, O_P_VC),
        target=np.stack([flow_target, values["target_vena_cava_pressure"]], axis=1),
        direction=np.stack([volume_direction, gauge], axis=1),
        slope=np.stack([slope, np.ones_like(slope)], axis=1),
        tolerance=float(cal["tolerance"]),
        max_step=(float(cal["max_step_ml"]), float(cal["max_pressure_step_mmhg"])),
        volume_states=volume_mask,
    )


def fastest_time_constant(params: np.ndarray) -> np.ndarray:
    """Fastest time constant (s) of each parameter row: R times the series compliance.

    Open valves against the chambers at peak elastance, the liver between the portal node
    and the vena cava, and the small venous resistances. It sets the RK4 step of a sample
    (:func:`~metacirc.models.solver.steps_for_time_constant`); only a near-zero porto-caval
    gradient (a tiny liver resistance) makes it shorter than the aortic valve's ~2 ms.
    """
    r_min = 10.0 ** params[:, P_LOG_RMIN]

    def chamber(k: int, peak: bool) -> np.ndarray:
        base = P_CHAMBERS[k]
        return params[:, base + CH_PASSIVE] + (params[:, base + CH_ACTIVE] if peak else 0.0)

    e = {name: params[:, col] for name, col in (("ar", P_E_AR), ("pv", P_E_PV), ("sv", P_E_SV),
                                                ("vc", P_E_VC), ("pa", P_E_PA),
                                                ("pvn", P_E_PVN))}
    candidates = (
        r_min / (chamber(1, True) + e["ar"]),  # aortic valve
        r_min / (chamber(3, True) + e["pa"]),  # pulmonary valve
        r_min / (chamber(0, True) + chamber(1, False)),  # mitral valve
        r_min / (chamber(2, True) + chamber(3, False)),  # tricuspid valve
        params[:, P_R_LIVER] / (e["pv"] + e["vc"]),
        params[:, P_R_VC] / (e["vc"] + chamber(2, True)),
        params[:, P_R_VEN] / (e["sv"] + e["vc"]),
        params[:, P_R_PA] / (e["pa"] + e["pvn"]),
        params[:, P_R_PVN] / (e["pvn"] + chamber(0, True)),
    )
    return np.minimum.reduce(candidates)


def cycle_values(observed: np.ndarray, params: np.ndarray) -> dict[str, np.ndarray]:
    """The twelve outputs (units as in liver.yaml) from a final cycle's observables.

    ``params`` are the rows the cycle ran with (the ventricles' onsets place end-diastole).
    The final cycle starts at phase 0 of the beat.
    """
    period = params[:, P_PERIOD]
    lv_onset = params[:, P_LV + CH_ONSET] / period
    rv_onset = params[:, P_RV + CH_ONSET] / period
    return {
        "mean_arterial_pressure": co.cycle_mean(observed, O_P_AR),
        "portal_pressure": co.cycle_mean(observed, O_P_PV),
        "vena_cava_pressure": co.cycle_mean(observed, O_P_VC),
        "cardiac_output": co.cardiac_output_l_min(observed, O_Q_ARTERIAL),
        "hepatic_artery_flow": co.cycle_mean(observed, O_Q_HA) * co.ML_PER_S_TO_L_PER_MIN,
        "portal_vein_flow": co.cycle_mean(observed, O_Q_DIG) * co.ML_PER_S_TO_L_PER_MIN,
        "lv_ejection_fraction": co.ejection_fraction(observed, O_V_LV),
        "mean_la_pressure": co.cycle_mean(observed, O_P_LA),
        "peak_pa_pressure": co.cycle_max(observed, O_P_PA),
        "ra_end_diastolic_volume": co.value_at_phase(observed, O_V_RA, rv_onset),
        "rv_end_diastolic_volume": co.end_diastolic_volume(observed, O_V_RV),
        "la_end_diastolic_volume": co.value_at_phase(observed, O_V_LA, lv_onset),
    }


def calibration_misses(values: dict[str, np.ndarray], achieved: dict[str, np.ndarray], j: int,
                       settings: dict[str, Any]) -> str:
    """Which calibration target sample ``j`` misses, and by how much ("" if none)."""
    cal = settings["calibration"]
    tolerance = float(cal["tolerance"])
    targets = [("cardiac_output", "target_cardiac_output", "CO", "L/min")]
    if cal["mode"] == "six_targets":
        targets.append(("vena_cava_pressure", "target_vena_cava_pressure",
                        "vena cava pressure", "mmHg"))
    missed = []
    for output, target, label, unit in targets:
        want, got = values[target][j], achieved[output][j]
        if not abs(got - want) <= tolerance * abs(want):
            missed.append(f"the target {label} {want:.4g} {unit}: got {got:.4g} {unit} "
                          f"({got - want:+.3g} {unit})")
    return "calibration missed " + " and ".join(missed) if missed else ""


def thoracic_pressure_outside_range(thoracic_pressure: float, target_vena_cava: float,
                                    settings: dict[str, Any]) -> str:
    """Why a calibrated intrathoracic pressure (mmHg) is not allowed ("" when it is).

    Outside ``calibration.intrathoracic_pressure_range_mmhg`` the patient's vena cava
    target is out of this heart's reach: at the nearest allowed value every pressure
    would sit lower (or higher) by the excess, so the vena cava pressure would miss its
    target by that much.
    """
    cal = settings["calibration"]
    if cal["mode"] != "six_targets":
        return ""
    low, high = (float(v) for v in cal["intrathoracic_pressure_range_mmhg"])
    if low <= thoracic_pressure <= high:
        return ""
    bound = low if thoracic_pressure < low else high
    return (
        f"target vena cava pressure {target_vena_cava:.4g} mmHg needs an intrathoracic "
        f"pressure of {thoracic_pressure:.3g} mmHg, outside the allowed [{low:g}, {high:g}] "
        f"mmHg: at {bound:g} mmHg the vena cava pressure misses its target by "
        f"{bound - thoracic_pressure:+.3g} mmHg"
    )


class LiverModel(Model):
    """Model 1: portal pressure after partial hepatectomy; see the module docstring."""

    name: ClassVar[str] = "liver"

    def __init__(self, space, variant: str | None = None) -> None:
        super().__init__(space, variant)
        #: The settled options (shipped defaults completed by the file's and the study's,
        #: every value checked: metacirc.models.load_model, once for the three models).
        self.settings = space.options
        self.solver_options = PeriodicOptions.from_options(self.settings["solver"])

    def steps_per_cycle(self, params: np.ndarray) -> np.ndarray:
        """RK4 steps per beat of each parameter row: the option, more for stiff samples."""
        return steps_for_time_constant(
            params[:, P_PERIOD], fastest_time_constant(params), self.solver_options,
            max_steps=int(self.settings["solver"]["max_steps_per_cycle"]),
        )

    def preoperative(self, values: dict[str, np.ndarray]) -> tuple[PeriodicSolution, np.ndarray]:
        """Calibrated pre-operative periodic solution and its parameter rows (valid samples)."""
        r_veins = self.settings["resistances_mmhg_s_per_ml"]["systemic_veins"]
        res = target_resistances(values, r_veins)
        params = build_parameters(values, self.settings, res["liver"], res)
        cal = self.settings["calibration"]
        fixed = None
        if cal["mode"] == "cardiac_output":
            fixed = np.full(len(params), float(cal["intrathoracic_pressure_mmhg"]))
        y0 = initial_state(values, params, fixed)
        solution = solve_periodic(
            liver_rhs_driven, liver_observe_driven, N_OBSERVED, y0, params,
            params[:, P_PERIOD], self.solver_options,
            calibration_for(values, params, self.settings), self.steps_per_cycle(params),
            state_floor(self.solver_options), DRIVE,
        )
        return solution, params

    def postoperative(self, values: dict[str, np.ndarray], pre: PeriodicSolution,
                      pre_params: np.ndarray) -> tuple[PeriodicSolution, np.ndarray]:
        """Periodic solution after resection, from the pre-operative state, same volume."""
        params = pre_params.copy()
        set_liver_resistance(params, resected_liver_resistance(
            pre_params[:, P_R_LIVER], values["left_liver_volume"], values["right_liver_volume"],
            self.settings["resection"],
        ))
        solution = solve_periodic(
            liver_rhs_driven, liver_observe_driven, N_OBSERVED, pre.state, params,
            params[:, P_PERIOD], self.solver_options,
            steps_per_cycle=self.steps_per_cycle(params),
            state_floor=state_floor(self.solver_options), drive=DRIVE,
        )
        return solution, params

    def _simulate(self, values: dict[str, np.ndarray]) -> SimulationResult:
        n = len(values["heart_rate"])
        status, reason = ok_status(n)
        outputs = {name: np.full(n, np.nan) for name in OUTPUT_NAMES}
        extras = {f"pre_{name}": np.full(n, np.nan) for name in OUTPUT_NAMES}
        for name in EXTRA_NAMES:
            extras[name] = np.full(n, np.nan)
        r_veins = self.settings["resistances_mmhg_s_per_ml"]["systemic_veins"]
        broken = constraint_reasons(values, r_veins)
        for i in np.flatnonzero(broken != ""):
            status[i] = CONSTRAINT_VIOLATED
            reason[i] = str(broken[i])
        valid = np.flatnonzero(broken == "")
        if valid.size:
            self._run_batch({k: v[valid] for k, v in values.items()}, valid, status, reason,
                            outputs, extras)
        return SimulationResult(outputs=outputs, status=status, reason=reason, extras=extras)

    def _run_batch(self, values, idx, status, reason, outputs, extras) -> None:
        """Simulate one batch of valid samples ``idx``; fill the result arrays in place."""
        pre, pre_params = self.preoperative(values)
        pre_values = cycle_values(pre.observed, pre_params)
        thorax = pre.state[:, TH]
        for j, i in enumerate(idx):
            if not pre.finite[j]:
                status[i], reason[i] = NON_FINITE, "pre-operative simulation became non-finite"
            elif not pre.converged[j]:
                missed = calibration_misses(values, pre_values, j, self.settings)
                if pre.last_change[j] < self.solver_options.tolerance and missed:
                    status[i] = CALIBRATION_FAILED
                    reason[i] = f"{missed} after {pre.cycles[j]} cycles"
                else:
                    status[i] = NOT_CONVERGED
                    reason[i] = (
                        f"pre-operative periodic state not reached in {pre.cycles[j]} cycles "
                        f"(residual {pre.residual[j]:.3g})"
                    )
            else:
                outside = thoracic_pressure_outside_range(
                    thorax[j], values["target_vena_cava_pressure"][j], self.settings)
                if outside:
                    status[i], reason[i] = CALIBRATION_FAILED, outside
        ok_pre = np.array([status[i] == OK for i in idx], dtype=bool)
        good = np.flatnonzero(pre.converged & pre.finite & ok_pre)
        for name in OUTPUT_NAMES:
            extras[f"pre_{name}"][idx[good]] = pre_values[name][good]
        extras["stressed_blood_volume_ml"][idx] = stressed_volume(pre.state, pre_params)
        extras["intrathoracic_pressure_mmhg"][idx] = thorax
        extras["pre_cycles"][idx] = pre.cycles
        extras["pre_liver_resistance_mmhg_s_per_ml"][idx] = pre_params[:, P_R_LIVER]
        if good.size == 0:
            return
        sub = {k: v[good] for k, v in values.items()}
        if good.size == idx.size:
            pre_sub = pre  # the usual case: no copy of the observables (about 30 kB a run)
        else:
            pre_sub = PeriodicSolution(pre.state[good], pre.observed[good], pre.cycles[good],
                                       pre.converged[good], pre.finite[good])
        post, post_params = self.postoperative(sub, pre_sub, pre_params[good])
        post_values = cycle_values(post.observed, post_params)
        for j, i in enumerate(idx[good]):
            if not post.finite[j]:
                status[i], reason[i] = NON_FINITE, "post-operative simulation became non-finite"
            elif not post.converged[j]:
                status[i] = NOT_CONVERGED
                reason[i] = (
                    f"post-operative periodic state not reached in {post.cycles[j]} cycles "
                    f"(residual {post.residual[j]:.3g})"
                )
        for name in OUTPUT_NAMES:
            outputs[name][idx[good]] = post_values[name]
        extras["post_cycles"][idx[good]] = post.cycles
        extras["post_liver_resistance_mmhg_s_per_ml"][idx[good]] = post_params[:, P_R_LIVER]

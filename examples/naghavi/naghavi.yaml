# ModularCirc's Naghavi closed-loop model (PyPI ModularCirc 0.3.0), as in AutoEmulate's
# cardiac case study: its 16 parameters with the case study's ranges (the case study's
# naghavi_model_parameters.json: base value x [0.5, 1.5], the two k_pas x [0.333, 1.5]) and
# its four outputs, summary statistics of the LV pressure. Run by
# examples/naghavi/naghavi_run.py in the example's own virtual environment.
#
# Units are ModularCirc's: time in ms, so resistances in mmHg ms/mL (1125 mmHg ms/mL =
# 1.125 mmHg s/mL), compliances mL/mmHg, elastances mmHg/mL, volumes mL, k_pas 1/mL.
# Defaults: ModularCirc's NaghaviModelParameters, except lv_k_pas 0.03 (the case study's
# base value; ModularCirc's own is 0.027). Every parameter not listed keeps ModularCirc's
# default (the case study does the same: its JSON's single values are not applied).
name: naghavi
title: "ModularCirc's Naghavi model (AutoEmulate cardiac case study)"
description: >
  Aorta, systemic arteries and vena cava (RLC compartments, L = 0), non-ideal diode aortic
  and mitral valves, left atrium and left ventricle with mixed (linear active, exponential
  passive) elastance; 1,000 ms beats in 1 ms steps, LSODA, at most 30 cycles, stopped when
  every pressure and volume repeats to 1 % of the previous cycle.

inputs:
  - name: ao_r
    symbol: "R_ao"
    unit: mmHg ms/mL
    low: 120.0
    high: 360.0
    default: 240.0
    description: Aorta resistance (ModularCirc Rlc_component 'ao', r).
  - name: ao_c
    symbol: "C_ao"
    unit: mL/mmHg
    low: 0.15
    high: 0.45
    default: 0.3
    description: Aorta compliance ('ao', c).
  - name: art_r
    symbol: "R_art"
    unit: mmHg ms/mL
    low: 562.5
    high: 1687.5
    default: 1125.0
    description: Systemic arteries resistance ('art', r).
  - name: art_c
    symbol: "C_art"
    unit: mL/mmHg
    low: 1.5
    high: 4.5
    default: 3.0
    description: Systemic arteries compliance ('art', c).
  - name: ven_r
    symbol: "R_ven"
    unit: mmHg ms/mL
    low: 4.5
    high: 13.5
    default: 9.0
    description: Vena cava resistance ('ven', r).
  - name: ven_c
    symbol: "C_ven"
    unit: mL/mmHg
    low: 66.65
    high: 199.95
    default: 133.3
    description: Vena cava compliance ('ven', c).
  - name: av_r
    symbol: "R_av"
    unit: mmHg ms/mL
    low: 3.0
    high: 9.0
    default: 6.0
    description: Aortic valve resistance ('av', r; non-ideal diode valve).
  - name: mv_r
    symbol: "R_mv"
    unit: mmHg ms/mL
    low: 2.05
    high: 6.15
    default: 4.1
    description: Mitral valve resistance ('mv', r).
  - name: la_e_pas
    symbol: "E_pas,la"
    unit: mmHg/mL
    low: 0.22
    high: 0.66
    default: 0.44
    description: Left atrium passive elastance ('la', E_pas).
  - name: la_e_act
    symbol: "E_act,la"
    unit: mmHg/mL
    low: 0.225
    high: 0.675
    default: 0.45
    description: Left atrium active elastance ('la', E_act).
  - name: la_v_ref
    symbol: "V_ref,la"
    unit: mL
    low: 5.0
    high: 15.0
    default: 10.0
    description: Left atrium reference volume ('la', v_ref).
  - name: la_k_pas
    symbol: "k_pas,la"
    unit: 1/mL
    low: 0.01665
    high: 0.075
    default: 0.05
    description: Left atrium passive stiffness exponent ('la', k_pas).
  - name: lv_e_pas
    symbol: "E_pas,lv"
    unit: mmHg/mL
    low: 0.5
    high: 1.5
    default: 1.0
    description: Left ventricle passive elastance ('lv', E_pas).
  - name: lv_e_act
    symbol: "E_act,lv"
    unit: mmHg/mL
    low: 1.5
    high: 4.5
    default: 3.0
    description: Left ventricle active elastance ('lv', E_act).
  - name: lv_v_ref
    symbol: "V_ref,lv"
    unit: mL
    low: 5.0
    high: 15.0
    default: 10.0
    description: Left ventricle reference volume ('lv', v_ref).
  - name: lv_k_pas
    symbol: "k_pas,lv"
    unit: 1/mL
    low: 0.00999
    high: 0.045
    default: 0.03
    description: Left ventricle passive stiffness exponent ('lv', k_pas).

# No `range:`: the study trains on every converged run (filter.train_on: converged), as the
# case study kept every run that did not fail.
outputs:
  - name: lv_pressure_min
    unit: mmHg
    description: Minimum LV pressure over the last (converged) cycle.
  - name: lv_pressure_max
    unit: mmHg
    description: Maximum LV pressure over the last cycle.
  - name: lv_pressure_mean
    unit: mmHg
    description: Time mean of the LV pressure over the last cycle (trapezoid rule).
  - name: lv_pressure_range
    unit: mmHg
    description: Maximum minus minimum LV pressure over the last cycle.

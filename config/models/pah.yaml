# Model 2: pulmonary arterial hypertension and a Potts shunt.
#
# Four single-fibre chambers (Arts geometry, Arts–Kerckhoffs active stress) in a closed
# loop with upper and lower body, ascending and descending aorta, aortic arch, main, left
# and right pulmonary arteries, pulmonary and systemic veins, and a Potts shunt from the
# main PA (default; option shunt_origin: left_pa) to the descending aorta. Equations:
# workflow/metacirc/models/pah.py and components/fibre.py.
#
# The full parameter set is exposed (for Morris screening); the ten metamodel inputs of the
# paper (Table model2inputsoutputs) have sampled: true, with the ranges (low, high) below.
# Defaults of the other parameters are paediatric values (at 90 bpm), except where the
# calibration to the paper's patient moved them (pulmonary arterial compliances x1.4,
# ventricular twitch duration slope 0.16 -> 0.14 s/um, separate inflow/outflow valve
# resistances) so that the pre-intervention model reaches the patient (Table patdata)
# inside the ranges of the ten inputs (tests/test_pah.py). The paper does not publish the
# ranges of the other parameters: they are about +-30 % around the default (+-20 % for the
# blood volume, narrower for the sarcomere constants), the choice of this project; they
# set what a Morris screening of the full set compares.
name: pah
title: "Model 2: pulmonary arterial hypertension and a Potts shunt"
description: >
  Closed-loop circulation of a child with pulmonary arterial hypertension, driven by four
  single-fibre heart chambers, with a Potts shunt (left pulmonary artery to descending
  aorta) of diameter-dependent linear and quadratic resistance. Variant "post" has the
  shunt open, variant "pre" (pre-intervention) has no shunt flow. Outputs are taken on the
  periodic steady state.

inputs:
  # ---------------------------------------------------------------- the ten sampled inputs
  - name: pulmonary_vascular_resistance
    symbol: PVR
    unit: mmHg*s/mL
    low: 0.6
    high: 1.6
    default: 1.05
    sampled: true
    description: >
      Total pulmonary vascular resistance, left and right PA branches in parallel
      (1 Wood unit = 0.06 mmHg*s/mL).
  - name: systemic_vascular_resistance
    symbol: SVR
    unit: mmHg*s/mL
    low: 0.5
    high: 1.2
    default: 0.76
    sampled: true
    description: Total systemic vascular resistance, upper and lower body in parallel.
  - name: shunt_diameter
    symbol: d_shunt
    unit: mm
    low: 5.0
    high: 10.0
    default: 7.6
    sampled: true
    description: Inner diameter of the Potts shunt (left PA to descending aorta).
  - name: shunt_loss_coefficient
    symbol: k_shunt
    unit: "1"
    low: 0.5
    high: 3.0
    default: 3.0
    sampled: true
    description: >
      Dimensionless convective loss coefficient k of the shunt's quadratic resistance
      K = k*rho/(2A^2). The paper's UQ uses k_shunt = 3.0 and labels it mL^2/(mmHg*s^2);
      that label is taken as a misprint (see pah.py): the value is used as the
      dimensionless k.
  - name: ventricular_max_active_stress
    symbol: T_c
    unit: kPa
    low: 100.0
    high: 250.0
    default: 190.0
    sampled: true
    description: >
      Cardiac contractility: maximal active fibre stress T_0 of both ventricles.
  - name: rv_unloaded_volume
    symbol: V_RV0
    unit: mL
    low: 20.0
    high: 60.0
    default: 40.0
    sampled: true
    description: RV cavity volume at zero transmural pressure (fibre stretch 1).
  - name: rv_wall_volume
    symbol: V_wRV
    unit: mL
    low: 30.0
    high: 80.0
    default: 55.0
    sampled: true
    description: RV wall (myocardial) volume.
  - name: ra_wall_volume
    symbol: V_wRA
    unit: mL
    low: 5.0
    high: 20.0
    default: 12.0
    sampled: true
    description: RA wall (myocardial) volume.
  - name: proximal_distal_resistance_ratio
    symbol: r
    unit: "1"
    low: 0.05
    high: 0.3
    default: 0.2
    sampled: true
    description: >
      Ratio Rp:Rd of proximal to distal resistance in each of the four vascular beds
      (left and right lung, upper and lower body).
  - name: rv_activation_onset
    symbol: t_RV
    unit: s
    low: 0.08
    high: 0.20
    default: 0.12
    sampled: true
    description: RV activation onset after the start of the beat (atrial onset).
  # ---------------------------------------------------------------- heart
  - name: heart_rate
    symbol: HR
    unit: bpm
    low: 70.0
    high: 120.0
    default: 90.0
    sampled: false
    description: Heart rate; the period is 60/HR s.
  - name: lv_wall_volume
    symbol: V_wLV
    unit: mL
    low: 50.0
    high: 90.0
    default: 70.0
    sampled: false
    description: LV wall (myocardial) volume.
  - name: la_wall_volume
    symbol: V_wLA
    unit: mL
    low: 8.0
    high: 16.0
    default: 12.0
    sampled: false
    description: LA wall (myocardial) volume.
  - name: lv_unloaded_volume
    symbol: V_LV0
    unit: mL
    low: 20.0
    high: 36.0
    default: 28.0
    sampled: false
    description: LV cavity volume at zero transmural pressure.
  - name: la_unloaded_volume
    symbol: V_LA0
    unit: mL
    low: 8.0
    high: 16.0
    default: 12.0
    sampled: false
    description: LA cavity volume at zero transmural pressure.
  - name: ra_unloaded_volume
    symbol: V_RA0
    unit: mL
    low: 8.0
    high: 16.0
    default: 12.0
    sampled: false
    description: RA cavity volume at zero transmural pressure.
  - name: atrial_max_active_stress
    symbol: T_0,A
    unit: kPa
    low: 40.0
    high: 80.0
    default: 60.0
    sampled: false
    description: Maximal active fibre stress T_0 of both atria.
  - name: lv_activation_onset
    symbol: t_LV
    unit: s
    low: 0.08
    high: 0.20
    default: 0.12
    sampled: false
    description: LV activation onset after the start of the beat.
  - name: la_activation_onset
    symbol: t_LA
    unit: s
    low: 0.0
    high: 0.05
    default: 0.0
    sampled: false
    description: LA activation onset after the start of the beat.
  - name: ra_activation_onset
    symbol: t_RA
    unit: s
    low: 0.0
    high: 0.05
    default: 0.0
    sampled: false
    description: RA activation onset after the start of the beat.
  - name: ventricular_passive_scale
    symbol: c_1,V
    unit: kPa
    low: 0.2
    high: 0.4
    default: 0.3
    sampled: false
    description: Scale c_1 of the ventricles' exponential passive fibre stress.
  - name: ventricular_passive_exponent
    symbol: c_2,V
    unit: "1"
    low: 9.0
    high: 15.0
    default: 12.0
    sampled: false
    description: Exponent c_2 of the ventricles' exponential passive fibre stress.
  - name: atrial_passive_scale
    symbol: c_1,A
    unit: kPa
    low: 0.2
    high: 0.4
    default: 0.3
    sampled: false
    description: Scale c_1 of the atria's exponential passive fibre stress.
  - name: atrial_passive_exponent
    symbol: c_2,A
    unit: "1"
    low: 9.0
    high: 15.0
    default: 12.0
    sampled: false
    description: Exponent c_2 of the atria's exponential passive fibre stress.
  - name: ventricular_twitch_duration_slope
    symbol: b_V
    unit: s/um
    low: 0.11
    high: 0.17
    default: 0.14
    sampled: false
    description: >
      Ventricular twitch duration per sarcomere length, t_max = b (l_s - l_d).
  - name: atrial_twitch_duration_slope
    symbol: b_A
    unit: s/um
    low: 0.06
    high: 0.10
    default: 0.08
    sampled: false
    description: Atrial twitch duration per sarcomere length.
  - name: twitch_rise_time
    symbol: tau_r
    unit: s
    low: 0.055
    high: 0.095
    default: 0.075
    sampled: false
    description: Rise time constant of the twitch (all chambers).
  - name: twitch_decay_time
    symbol: tau_d
    unit: s
    low: 0.11
    high: 0.19
    default: 0.15
    sampled: false
    description: Decay time constant of the twitch (all chambers).
  - name: sarcomere_reference_length
    symbol: l_s0
    unit: um
    low: 1.8
    high: 2.0
    default: 1.9
    sampled: false
    description: Sarcomere length at the unloaded cavity volume (fibre stretch 1).
  - name: series_elastic_stiffness
    symbol: E_a
    unit: 1/um
    low: 15.0
    high: 25.0
    default: 20.0
    sampled: false
    description: Stiffness E_a of the series elastic element of the sarcomere.
  - name: isometric_length_slope
    symbol: a_l
    unit: 1/um
    low: 1.5
    high: 2.5
    default: 2.0
    sampled: false
    description: Steepness a_l of the length dependence of active stress.
  - name: contractile_reference_length
    symbol: l_c0
    unit: um
    low: 1.45
    high: 1.55
    default: 1.5
    sampled: false
    description: Contractile-element length below which no active stress develops.
  - name: twitch_length_offset
    symbol: l_d
    unit: um
    low: -0.6
    high: -0.4
    default: -0.5
    sampled: false
    description: Length offset l_d of the twitch duration, t_max = b (l_s - l_d).
  - name: unloaded_shortening_velocity
    symbol: v_0
    unit: um/s
    low: 5.5
    high: 9.5
    default: 7.5
    sampled: false
    description: Unloaded sarcomere shortening velocity v_0.
  # ---------------------------------------------------------------- circulation
  - name: ascending_aorta_compliance
    symbol: C_AA
    unit: mL/mmHg
    low: 0.28
    high: 0.52
    default: 0.4
    sampled: false
    description: Compliance of the ascending aorta.
  - name: descending_aorta_compliance
    symbol: C_DA
    unit: mL/mmHg
    low: 0.21
    high: 0.39
    default: 0.3
    sampled: false
    description: Compliance of the descending aorta.
  - name: upper_body_compliance
    symbol: C_UB
    unit: mL/mmHg
    low: 0.28
    high: 0.52
    default: 0.4
    sampled: false
    description: Compliance of the upper-body arterial bed.
  - name: lower_body_compliance
    symbol: C_LB
    unit: mL/mmHg
    low: 0.35
    high: 0.65
    default: 0.5
    sampled: false
    description: Compliance of the lower-body arterial bed.
  - name: systemic_venous_compliance
    symbol: C_SV
    unit: mL/mmHg
    low: 17.5
    high: 32.5
    default: 25.0
    sampled: false
    description: Compliance of the systemic veins.
  - name: main_pa_compliance
    symbol: C_MPA
    unit: mL/mmHg
    low: 0.4
    high: 0.7
    default: 0.55
    sampled: false
    description: Compliance of the main pulmonary artery.
  - name: left_pa_compliance
    symbol: C_LPA
    unit: mL/mmHg
    low: 0.3
    high: 0.55
    default: 0.42
    sampled: false
    description: Compliance of the left PA bed (between its proximal and distal resistances).
  - name: right_pa_compliance
    symbol: C_RPA
    unit: mL/mmHg
    low: 0.3
    high: 0.55
    default: 0.42
    sampled: false
    description: Compliance of the right PA bed.
  - name: pulmonary_venous_compliance
    symbol: C_PV
    unit: mL/mmHg
    low: 5.5
    high: 10.5
    default: 8.0
    sampled: false
    description: Compliance of the pulmonary veins.
  - name: aortic_arch_resistance
    symbol: R_arch
    unit: mmHg*s/mL
    low: 0.014
    high: 0.026
    default: 0.02
    sampled: false
    description: Resistance of the aortic arch, ascending to descending aorta.
  - name: systemic_venous_resistance
    symbol: R_SV
    unit: mmHg*s/mL
    low: 0.014
    high: 0.026
    default: 0.02
    sampled: false
    description: Resistance from the systemic veins into the RA.
  - name: pulmonary_venous_resistance
    symbol: R_PV
    unit: mmHg*s/mL
    low: 0.014
    high: 0.026
    default: 0.02
    sampled: false
    description: Resistance from the pulmonary veins into the LA.
  - name: pa_left_flow_fraction
    symbol: f_L
    unit: "1"
    low: 0.35
    high: 0.55
    default: 0.45
    sampled: false
    description: >
      Share of the pulmonary flow taken by the left lung; the left and right branch
      resistances are PVR/f_L and PVR/(1 - f_L).
  - name: upper_body_flow_fraction
    symbol: f_U
    unit: "1"
    low: 0.25
    high: 0.45
    default: 0.35
    sampled: false
    description: >
      Share of the systemic flow taken by the upper body; branch resistances SVR/f_U and
      SVR/(1 - f_U).
  - name: blood_volume
    symbol: V_blood
    unit: mL
    low: 600.0
    high: 900.0
    default: 750.0
    sampled: false
    description: >
      Blood held by the model: the four cavity volumes plus the stressed volumes of the
      nine compliant vessels (unstressed vessel volume is not modelled).
  - name: inflow_valve_resistance
    symbol: R_AV
    unit: mmHg*s/mL
    low: 0.007
    high: 0.013
    default: 0.01
    sampled: false
    description: Resistance of the open mitral and tricuspid valves.
  - name: outflow_valve_resistance
    symbol: R_SL
    unit: mmHg*s/mL
    low: 0.02
    high: 0.04
    default: 0.03
    sampled: false
    description: >
      Resistance of the open aortic and pulmonary valves (7.5 mmHg peak systolic gradient
      at 250 mL/s with the default).
  # ---------------------------------------------------------------- shunt
  - name: shunt_length
    symbol: l_shunt
    unit: cm
    low: 1.4
    high: 2.6
    default: 2.0
    sampled: false
    description: Length of the shunt (Poiseuille resistance 8*mu*l/(pi*r^4)).
  - name: blood_viscosity
    symbol: mu
    unit: P
    low: 0.03
    high: 0.05
    default: 0.04
    sampled: false
    description: Dynamic viscosity of blood (poise, g/(cm*s)).
  - name: blood_density
    symbol: rho
    unit: g/mL
    low: 1.04
    high: 1.08
    default: 1.06
    sampled: false
    description: Density of blood.

outputs:
  - name: rv_stroke_volume
    unit: mL
    description: RV stroke volume, max - min RV volume over the beat.
    range: [10.0, 120.0]
  - name: lv_stroke_volume
    unit: mL
    description: LV stroke volume, max - min LV volume over the beat.
    range: [10.0, 120.0]
  - name: mean_aortic_pressure
    unit: mmHg
    description: Mean ascending-aortic pressure over the beat.
    range: [40.0, 120.0]
  - name: mean_pa_pressure
    unit: mmHg
    description: Mean main-PA pressure over the beat.
    range: [15.0, 130.0]
  - name: mean_shunt_gradient
    unit: mmHg
    description: >
      Mean pressure difference across the shunt, PA (shunt origin) minus descending aorta;
      without a shunt the same difference between the two vessels.
    range: [-30.0, 60.0]
  - name: pa_diastolic_pressure
    unit: mmHg
    description: Diastolic (minimum) main-PA pressure.
    range: [5.0, 110.0]
  - name: pa_systolic_pressure
    unit: mmHg
    description: Systolic (maximum) main-PA pressure.
    range: [20.0, 160.0]
  - name: aortic_systolic_pressure
    unit: mmHg
    description: Systolic (maximum) ascending-aortic pressure.
    range: [50.0, 160.0]
  - name: aortic_diastolic_pressure
    unit: mmHg
    description: Diastolic (minimum) ascending-aortic pressure.
    range: [25.0, 100.0]
  - name: qp_qs_ratio
    unit: "1"
    description: >
      Pulmonary-to-systemic flow ratio: mean flow through the lungs' distal resistances
      over mean flow through the systemic beds' distal resistances (1 without a shunt;
      below 1 when the shunt carries blood from the PA to the aorta, above 1 when it
      carries blood the other way, at low PVR and high SVR).
    range: [0.3, 2.0]

options:
  # Where the shunt leaves the pulmonary circulation. main_pa (default): the inlet of the
  # left PA, which in this lumped topology has the main-PA pressure (the left PA's own
  # impedance is the proximal resistance Rp of its bed), as in the 3D-0D model where the
  # shunt leaves the left PA upstream of its outlet Windkessel. left_pa: the left PA bed
  # compliance, downstream of Rp (the shunt then sees the bed pressure, a few mmHg lower).
  shunt_origin: main_pa
  # Periodic solver (workflow/metacirc/models/solver.py), the layout of every model's
  # solver section: beats at most, relative tolerance of the periodic state, RK4 steps per
  # beat, output grid points per beat, Anderson memory and plain warm-up beats.
  # tolerance 1e-4 (1e-3 left Qp:Qs up to 2e-3 off 1 without a shunt; 1e-4 costs about
  # one beat more per run, see benchmarks/results/bench_pah.json).
  # Per-sample step refinement (the solver's solve_refined): a sample whose estimated
  # fastest valve-coupled rate times the step exceeds stiffness_limit (or that fails) is
  # solved again with twice the steps, up to max_steps_per_cycle; one still above the limit
  # there gets the status too_stiff (its reason gives the fastest time constant and the
  # steps it would need).
  # Flow balance (solve_refined): a periodic sample whose final beat's mean flows miss
  # (Q_p + Q_shunt - Q_s)/Q_s = 0 (Qp:Qs = 1 without a shunt) by more than
  # flow_balance_tolerance is continued with a ten times tighter tolerance, up to three
  # times; if still off, it is not_converged (null: no test).
  solver:
    max_cycles: 60
    tolerance: 1.0e-4
    steps_per_cycle: 600
    samples_per_cycle: 200
    acceleration_window: 5
    warmup_cycles: 2
    stiffness_limit: 3.0
    max_steps_per_cycle: 4800
    flow_balance_tolerance: 1.0e-4

# Model 1: portal pressure after partial hepatectomy.
#
# Closed-loop circulation with four time-varying elastance chambers, smooth valves, a
# pulmonary circulation, systemic arteries feeding the hepatic artery and the digestive
# organs (both into the portal node) and the remaining circulation, two hemi-livers in
# parallel draining the portal node into the vena cava. The six targets set the
# peripheral resistances; the stressed blood volume and the intrathoracic pressure are
# calibrated so that the pre-operative cardiac output and vena cava pressure equal their
# targets (then all six targets hold); the resection is then simulated at the same blood
# volume and intrathoracic pressure. Equations: workflow/metacirc/models/liver.py.
name: liver
title: "Model 1: portal pressure after partial hepatectomy"
description: >
  Ten volume states (four chambers, systemic arteries, portal node, systemic veins, vena
  cava, pulmonary arteries and veins) and the calibrated intrathoracic pressure. Outputs are
  post-resection periodic-state values;
  the pre-resection values are kept as extra columns named pre_<output>.

inputs:
  - name: lv_active_elastance
    symbol: Ea_LV
    unit: mmHg/mL
    low: 1.5
    high: 4.0
    default: 2.75
    description: Active (contractile) elastance of the left ventricle.
  - name: lv_passive_elastance
    symbol: Eb_LV
    unit: mmHg/mL
    low: 0.04
    high: 0.12
    default: 0.08
    description: Baseline (passive) elastance of the left ventricle.
  - name: rv_active_elastance
    symbol: Ea_RV
    unit: mmHg/mL
    low: 0.3
    high: 0.8
    default: 0.55
    description: Active elastance of the right ventricle.
  - name: rv_passive_elastance
    symbol: Eb_RV
    unit: mmHg/mL
    low: 0.03
    high: 0.07
    default: 0.05
    description: Baseline elastance of the right ventricle.
  - name: la_active_elastance
    symbol: Ea_LA
    unit: mmHg/mL
    low: 0.04
    high: 0.10
    default: 0.07
    description: Active elastance of the left atrium.
  - name: la_passive_elastance
    symbol: Eb_LA
    unit: mmHg/mL
    low: 0.05
    high: 0.13
    default: 0.09
    description: Baseline elastance of the left atrium.
  - name: ra_active_elastance
    symbol: Ea_RA
    unit: mmHg/mL
    low: 0.03
    high: 0.09
    default: 0.06
    description: Active elastance of the right atrium.
  - name: ra_passive_elastance
    symbol: Eb_RA
    unit: mmHg/mL
    low: 0.04
    high: 0.10
    default: 0.07
    description: Baseline elastance of the right atrium.
  - name: vena_cava_compliance
    symbol: C_vc
    unit: mL/mmHg
    low: 5.0
    high: 30.0
    default: 15.0
    description: Compliance of the vena cava (unstressed volume zero).
  - name: target_mean_arterial_pressure
    symbol: MAP_m
    unit: mmHg
    low: 60.0
    high: 100.0
    default: 85.0
    description: Measured pre-operative mean arterial pressure; sets the peripheral resistances.
  - name: target_portal_pressure
    symbol: P_PV,m
    unit: mmHg
    low: 6.0
    high: 18.0
    default: 10.0
    description: Measured pre-operative portal vein pressure; sets the liver resistance.
  - name: target_vena_cava_pressure
    symbol: P_VC,m
    unit: mmHg
    low: 2.0
    high: 10.0
    default: 5.35
    description: >
      Measured pre-operative vena cava pressure; the intrathoracic pressure is calibrated to
      it (options.calibration). The default is the value the default heart produces at an
      intrathoracic pressure of 0, so that the two calibration modes agree there.
  - name: target_cardiac_output
    symbol: CO_m
    unit: L/min
    low: 3.0
    high: 7.0
    default: 5.0
    description: Measured pre-operative cardiac output; the blood volume is calibrated to it.
  - name: target_hepatic_artery_flow
    symbol: Q_HA,m
    unit: L/min
    low: 0.1
    high: 0.6
    default: 0.35
    description: Measured pre-operative hepatic artery flow.
  - name: target_portal_vein_flow
    symbol: Q_PV,m
    unit: L/min
    low: 0.5
    high: 1.6
    default: 1.0
    description: Measured pre-operative portal vein flow (the digestive organs' outflow).
  - name: left_liver_volume
    symbol: M_L
    unit: mL
    low: 250.0
    high: 900.0
    default: 500.0
    description: Volume of the left hemi-liver; its conductance share is M_L/(M_L + M_R).
  - name: right_liver_volume
    symbol: M_R
    unit: mL
    low: 500.0
    high: 1400.0
    default: 1000.0
    description: Volume of the right hemi-liver; its conductance share is M_R/(M_L + M_R).
  - name: heart_rate
    symbol: HR
    unit: bpm
    low: 50.0
    high: 100.0
    default: 75.0
    description: Heart rate; the period is 60/HR s.

outputs:
  - name: mean_arterial_pressure
    unit: mmHg
    description: Post-operative mean systemic arterial pressure (MAP, achieved).
  - name: portal_pressure
    unit: mmHg
    description: >
      Post-operative mean portal vein pressure (P_PV, achieved); post-hepatectomy portal
      hypertension is P_PV >= 21 mmHg (Allard 2013).
    range: [3.0, 40.0]
  - name: vena_cava_pressure
    unit: mmHg
    description: Post-operative mean vena cava pressure (P_VC, achieved).
  - name: cardiac_output
    unit: L/min
    description: >
      Post-operative cardiac output: mean aortic-valve flow, computed as the mean outflow of
      the systemic arteries (equal over a periodic beat, and smooth, so exactly averaged).
    range: [2.0, 9.0]
  - name: hepatic_artery_flow
    unit: L/min
    description: Post-operative mean hepatic artery flow (Q_HA).
  - name: portal_vein_flow
    unit: L/min
    description: Post-operative mean portal vein flow (Q_PV, the digestive organs' outflow).
  - name: lv_ejection_fraction
    unit: "1"
    description: Post-operative left ventricular ejection fraction, SV/EDV.
    range: [0.4, 0.8]
  - name: mean_la_pressure
    unit: mmHg
    description: Post-operative mean left atrial pressure (MLAP).
    range: [2.0, 20.0]
  - name: peak_pa_pressure
    unit: mmHg
    description: Post-operative peak (systolic) pulmonary artery pressure (PPAP).
    range: [10.0, 45.0]
  - name: ra_end_diastolic_volume
    unit: mL
    description: >
      Post-operative right atrial "end-diastolic" volume: the atrial volume at ventricular
      end-diastole, taken at the onset of RV contraction (the tricuspid valve closes a few
      ms later).
  - name: rv_end_diastolic_volume
    unit: mL
    description: Post-operative right ventricular end-diastolic volume (largest RV volume).
  - name: la_end_diastolic_volume
    unit: mL
    description: >
      Post-operative left atrial "end-diastolic" volume: the atrial volume at ventricular
      end-diastole, taken at the onset of LV contraction (the mitral valve closes a few ms
      later).

options:
  # Which liver is removed: right (right hepatectomy, the left lobe remains), left, or a
  # fraction f in (0, 1) of the liver's conductance (resistance R_liv/(1 - f)).
  resection: right
  # Fixed compliances (mL/mmHg) and resistances (mmHg s/mL), adult values.
  compliances_ml_per_mmhg:
    systemic_arteries: 1.5
    portal: 15.0
    systemic_veins: 60.0
    pulmonary_arteries: 10.0
    pulmonary_veins: 16.0
  resistances_mmhg_s_per_ml:
    pulmonary_arteries: 0.05
    pulmonary_veins: 0.03
    systemic_veins: 0.05
    vena_cava: 0.01
  # Smooth diode valves (Regazzoni): resistance r_min open, r_max closed (mmHg s/mL),
  # switched on a log scale by arctan(pi/2 * steepness * dP).
  valves:
    r_min: 0.0075
    r_max: 75006.2
    steepness_per_mmhg: 200.0
  # Chamber timing (fractions of the period) and unloaded volumes (mL), Regazzoni.
  chambers:
    la: {onset: 0.80, t_contraction: 0.17, t_relaxation: 0.17, v0_ml: 4.0}
    lv: {onset: 0.00, t_contraction: 0.34, t_relaxation: 0.17, v0_ml: 5.0}
    ra: {onset: 0.80, t_contraction: 0.17, t_relaxation: 0.17, v0_ml: 4.0}
    rv: {onset: 0.00, t_contraction: 0.34, t_relaxation: 0.17, v0_ml: 10.0}
  # Pressure-dependent liver resistance (0 = constant): R = R_ref / (1 + k (P_PV - P_PV,m))^2,
  # a distensible sinusoidal bed whose volume grows by the fraction k per mmHg.
  liver_distensibility_per_mmhg: 0.0
  # Pre-operative calibration (workflow/metacirc/models/liver.py, calibration_for).
  # mode six_targets: the stressed blood volume meets the target CO and the intrathoracic
  #   pressure (acting on the four chambers and the pulmonary vessels) meets the target
  #   vena cava pressure, so all six targets hold; a sample whose intrathoracic pressure
  #   falls outside intrathoracic_pressure_range_mmhg is calibration_failed.
  # mode cardiac_output: only the blood volume is calibrated (to CO), the intrathoracic
  #   pressure stays at intrathoracic_pressure_mmhg, and the vena cava pressure is
  #   whatever the heart gives (the paper's "achieved" P_VC).
  # tolerance: relative, on each calibrated mean; max_step_ml / max_pressure_step_mmhg:
  # the largest step of one beat.
  calibration:
    mode: six_targets
    tolerance: 1.0e-4
    max_step_ml: 500.0
    max_pressure_step_mmhg: 10.0
    intrathoracic_pressure_mmhg: 0.0
    intrathoracic_pressure_range_mmhg: [-10.0, 15.0]
  # Periodic solver (workflow/metacirc/models/solver.py): cycle cap, relative tolerance on
  # every state, output grid, RK4 steps per beat (at least steps_per_cycle, a multiple of
  # samples_per_cycle; more, up to max_steps_per_cycle, where a sample's fastest time
  # constant is shorter than two steps: the open aortic valve at high LV elastance and low
  # heart rate, a near-zero porto-caval gradient), Anderson memory and plain warm-up beats.
  # (How many samples run together is the study's simulation.batch_size.)
  solver:
    max_cycles: 150
    tolerance: 5.0e-5
    samples_per_cycle: 200
    steps_per_cycle: 200
    max_steps_per_cycle: 20000
    acceleration_window: 6
    warmup_cycles: 1

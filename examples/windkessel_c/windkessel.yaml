# A closed-loop left heart with a three-element Windkessel, written in C
# (examples/windkessel_c/windkessel.c holds the equations). Run through the command route:
# the workflow writes the input table, runs the compiled program, reads its output table.
#
# Units as the program: pressure mmHg, volume mL, time s, resistance mmHg s/mL, compliance
# mL/mmHg, elastance mmHg/mL. The defaults give 121/74 mmHg (mean 96), a stroke volume of
# 72 mL, an ejection fraction of 0.50 and a cardiac output of 5.0 L/min at 70 bpm; 95 % of
# a uniform sample of the ranges below falls inside every output's range.
name: windkessel
title: "Left heart + three-element Windkessel in C (metacirc example)"
description: >
  LV (time-varying elastance, half-cosine activation with systole 0.2 + 0.15 T s) ->
  aortic valve (diode) -> characteristic impedance Z_c -> arterial compliance C_a ->
  peripheral resistance R_p -> venous compliance C_v -> mitral valve (diode) -> LV, with a
  conserved stressed blood volume; fixed-step RK4 (step <= 0.5 ms, a whole number of steps
  per beat) beat after beat until the state repeats to 1e-7 of the stressed volume.

inputs:
  - name: heart_rate
    symbol: HR
    unit: bpm
    low: 50.0
    high: 110.0
    default: 70.0
    description: Heart rate; the beat lasts T = 60 / HR s.
  - name: e_max
    symbol: E_max
    unit: mmHg/mL
    low: 1.0
    high: 2.6
    default: 1.8
    description: End-systolic (maximal) elastance of the left ventricle (contractility).
  - name: e_min
    symbol: E_min
    unit: mmHg/mL
    low: 0.03
    high: 0.09
    default: 0.06
    description: Diastolic (minimal) elastance of the left ventricle (filling stiffness).
  - name: z_char
    symbol: Z_c
    unit: mmHg s/mL
    low: 0.02
    high: 0.1
    default: 0.05
    description: Characteristic impedance of the proximal aorta (Windkessel element 1).
  - name: c_arterial
    symbol: C_a
    unit: mL/mmHg
    low: 0.8
    high: 2.5
    default: 1.5
    description: Total arterial compliance (Windkessel element 2).
  - name: r_peripheral
    symbol: R_p
    unit: mmHg s/mL
    low: 0.6
    high: 1.6
    default: 1.0
    description: Total peripheral resistance (Windkessel element 3).
  - name: stressed_volume
    symbol: V_s
    unit: mL
    low: 420.0
    high: 720.0
    default: 580.0
    description: >
      Stressed blood volume of the loop (LV volume above v0_lv plus the stressed volumes
      of the two compliances); conserved.
  - name: v0_lv
    symbol: V_0
    unit: mL
    low: 5.0
    high: 20.0
    default: 10.0
    sampled: false
    description: Unstressed volume of the left ventricle (p_lv = E(t) (V_lv - V_0)).
  - name: c_venous
    symbol: C_v
    unit: mL/mmHg
    low: 20.0
    high: 80.0
    default: 40.0
    sampled: false
    description: Lumped venous (and pulmonary) compliance that fills the left ventricle.
  - name: r_valve
    symbol: R_v
    unit: mmHg s/mL
    low: 0.002
    high: 0.02
    default: 0.005
    sampled: false
    description: Resistance of an open valve (aortic and mitral); a closed valve lets no flow.

outputs:
  - name: systolic_pressure
    unit: mmHg
    range: [70.0, 220.0]
    description: Maximum aortic pressure (after Z_c) over the last, periodic beat.
  - name: diastolic_pressure
    unit: mmHg
    range: [30.0, 140.0]
    description: Minimum aortic pressure over the last beat.
  - name: mean_aortic_pressure
    unit: mmHg
    range: [50.0, 160.0]
    description: Time mean of the aortic pressure over the last beat.
  - name: stroke_volume
    unit: mL
    range: [20.0, 160.0]
    description: Left-ventricular end-diastolic minus end-systolic volume over the last beat.
  - name: ejection_fraction
    unit: "1"
    range: [0.2, 0.8]
    description: Stroke volume over end-diastolic volume.
  - name: cardiac_output
    unit: L/min
    range: [2.0, 12.0]
    description: Stroke volume times heart rate.

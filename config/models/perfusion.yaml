# Model 3: contrast-agent transport and organ perfusion (no source paper: built here).
#
# A flow-generator heart carries an intravenous bolus of a contrast agent (indocyanine green)
# around the body; the output is the agent's concentration in the organ of interest, 200
# samples over the window, behind a stenosis of area reduction s0. Equations and the
# reasons for every choice: workflow/metacirc/models/perfusion.py and transport.py.
name: perfusion
title: "Model 3: contrast-agent transport and organ perfusion behind a stenosis"
description: >
  Intravenous bolus -> heart and lungs (gamma chain propagator) -> arteries -> body
  (organ behind a stenosis, a fast recirculation pathway of mean transit tau, a slow
  well-mixed pathway holding the rest of the blood volume) -> veins -> heart and lungs
  again, summed over all passes, with first-order elimination at rate alpha everywhere.
  The organ is a well-mixed compartment driven by a half-sine pulsatile flow at the heart
  rate. The loop's volume is exactly body weight x specific blood volume, so the mixed
  plateau is dose/V_b less what was eliminated.

inputs:
  - name: stenosis_area_reduction
    symbol: s_0
    unit: "1"
    low: 0.0
    high: 0.9
    default: 0.0
    description: >
      Vascular anomaly intensity: fractional lumen-area reduction of the stenosis before
      the organ (0 healthy). With the default options it lowers the organ flow at default
      hemodynamics by 1.5 % at 0.3, 7 % at 0.5, 25 % at 0.7 and 68 % at 0.9.
  - name: cardiac_output
    symbol: CO
    unit: L/min
    low: 3.0
    high: 7.0
    default: 5.0
    description: Cardiac output set by the flow-generator heart.
  - name: mean_arterial_pressure
    symbol: MAP
    unit: mmHg
    low: 60.0
    high: 100.0
    default: 80.0
    description: >
      Mean arterial pressure driving the organ branch (venous pressure neglected); with
      CO and x_organ it sets the organ resistance R_o = MAP/(x_organ CO).
  - name: elimination_rate
    symbol: alpha
    unit: 1/s
    low: 0.001
    high: 0.005
    default: 0.0028
    description: >
      First-order elimination rate of the agent from blood (liver extraction); ICG plasma
      disappearance rate is about 0.17 /min = 0.0028 /s in healthy subjects and 0.06 /min
      = 0.001 /s in cirrhosis.
  - name: organ_flow_fraction
    symbol: x_organ
    unit: "1"
    low: 0.01
    high: 0.10
    default: 0.05
    description: >
      Share of the cardiac output that the organ would receive without a stenosis.
  - name: body_weight
    symbol: m
    unit: kg
    low: 50.0
    high: 100.0
    default: 70.0
    description: Body weight.
  - name: specific_blood_volume
    symbol: BV_spec
    unit: mL/kg
    low: 60.0
    high: 80.0
    default: 70.0
    description: Blood volume per kg of body weight; V_b = m BV_spec.
  - name: heart_rate
    symbol: H_r
    unit: bpm
    low: 50.0
    high: 100.0
    default: 70.0
    description: Heart rate, the period 60/H_r s of the pulsatile organ flow.
  - name: recirculation_time
    symbol: tau
    unit: s
    low: 10.0
    high: 40.0
    default: 20.0
    description: >
      Main recirculation time: mean transit from the arteries back to the veins through
      the fast systemic pathway (brain, kidneys, heart, upper body), which brings the
      recirculation peak back. It does not set the blood volume: the slow pathway takes
      whatever volume is left, so the loop always holds V_b.

outputs:
  - name: concentration
    unit: mg/L
    size: 200
    description: >
      Contrast-agent concentration in the organ's blood at 200 equispaced times from
      window_start_s to window_end_s (both included; 0-120 s by default, one sample every
      0.603 s). Columns concentration_000 ... concentration_199.
    # Its time grid: the size samples from the option window_start_s to window_end_s.
    time: {start: window_start_s, end: window_end_s, unit: s}
    # The scalar outputs its features stand for (a predicted signal's features are
    # compared with them), and the input whose low and high values make the healthy and
    # diseased examples of the signal figures.
    features: {peak_time: peak_time, peak: peak_concentration, area: area_under_curve}
    examples_input: stenosis_area_reduction
  - name: peak_time
    unit: s
    range: [4.0, 100.0]
    description: >
      Time of the organ concentration maximum over the window (fine grid, parabolic
      refinement); the first-pass peak unless the organ fills so slowly that the maximum
      comes later (severe stenosis at low flow).
  - name: peak_concentration
    unit: mg/L
    range: [1.0, 50.0]
    description: Maximum organ concentration over the window.
  - name: area_under_curve
    unit: mg*s/L
    range: [100.0, 2500.0]
    description: Integral of the organ concentration over the window (trapezoids, fine grid).
  - name: organ_flow
    unit: mL/s
    range: [0.2, 15.0]
    description: Mean organ blood flow behind the stenosis, solving MAP = R_o Q_o + K_s Q_o^2.

options:
  # Injection: a box of dose_mg over bolus_duration_s, starting at t = 0. 25 mg is the usual
  # adult ICG dose (0.25-0.5 mg/kg); the mixed plateau is dose/V_b, about 5 mg/L.
  dose_mg: 25.0
  bolus_duration_s: 3.0
  # Sampling window (s); the number of samples is the size of the concentration output.
  window_start_s: 0.0
  window_end_s: 120.0
  # Stenosis: K_s = K_t rho/(2 A0^2) (1/(1 - s0) - 1)^2 / 1333.22 mmHg s^2/mL^2.
  # K_t = 1.52 is the Young-Tsai turbulent loss coefficient (svZeroDSolver's default).
  # A0 = 0.04 cm^2 (diameter 2.26 mm, an organ-feeding artery with about 100 cm/s mean
  # velocity at the default organ flow of 4.2 mL/s) is chosen so that s0 over 0-0.9 spans
  # healthy to severely reduced perfusion at default hemodynamics: organ flow ratio 0.985
  # (s0 = 0.3), 0.93 (0.5), 0.75 (0.7), 0.32 (0.9). The same stenosis hurts a high-flow
  # organ more (K_s Q^2 term): at x_organ = 0.01 and CO = 3 L/min, s0 = 0.9 costs only 8 %,
  # at x_organ = 0.1, CO = 7 L/min and MAP = 60 mmHg it costs 89 %.
  blood_density_g_cm3: 1.06
  stenosis_reference_area_cm2: 0.04
  stenosis_loss_coefficient: 1.52
  # Heart and lungs (injection vein to arteries): mean transit T_hl = fraction * V_b/Q
  # (11.8 s at the defaults), gamma propagator of dispersion D (sd = T sqrt(D) = 4.6 s).
  heart_lung_transit_fraction: 0.2
  heart_lung_dispersion: 0.15
  # Body: the fast pathway takes this share of the non-organ flow with mean transit tau
  # (the input) and dispersion below; the slow pathway (the rest) holds the remaining
  # volume with mean transit T_slow = ((V_b - Q T_hl - V_o)/(Q - Q_o) - phi tau)/(1 - phi),
  # 69 s at the defaults; with phi = 0.4 it stays between 7.5 and 230 s over the whole
  # input space (checked at all 512 corners).
  fast_pathway_flow_fraction: 0.4
  fast_pathway_dispersion: 0.2
  slow_pathway_dispersion: 1.0
  # Organ blood volume V_o = k_o x_organ V_b: k_o is the ratio of the organ's share of blood
  # volume to its share of flow; 0.1 gives an organ mean transit of 5.9 s at the defaults.
  organ_volume_to_flow_share: 0.1
  # Pulsatile organ flow Q_o(t) = Q_o (1 - p + p g(t)), g a half-sine ejection over
  # systolic_fraction of each beat (mean 1). p = 0.3 gives a resistive index
  # (max - min)/max of 0.65, typical of renal and hepatic arteries; p = 1 is the bare flow
  # generator (no flow in diastole), p = 0 steady flow.
  systolic_fraction: 0.35
  organ_flow_pulsatility: 0.3
  # Recirculation: null sums all passes in closed form (exact); an integer n keeps the first
  # pass and n returns through the body (0: first pass only).
  recirculation_passes: null
  # Numerics. The arterial concentration is inverted from its Laplace transform by a damped
  # FFT of period transform_period_s (at least twice window_end_s) and step transform_step_s;
  # the organ compartment is integrated on steps of at most organ_max_step_s. Accuracy
  # against a direct time-domain sum over passes: tests/test_perfusion.py.
  transform_period_s: 512.0
  transform_step_s: 0.25
  organ_max_step_s: 0.02

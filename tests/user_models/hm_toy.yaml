# A user model for the history-matching tests (tests/test_history_matching_entry.py) whose
# non-implausible space is known in closed form: ya = a, yb = b * c, sum = a + b. With c held
# at 1 and ya, yb measured, the NROY space by the largest implausibility is the box
# |a - z_a| < 3 sd_a, |b - z_b| < 3 sd_b. The simulator is hm_toy.py.
name: hm_toy
title: History-matching toy user model
inputs:
  - {name: a, unit: mL, low: 0.0, high: 1.0, default: 0.5, description: first input}
  - {name: b, unit: mmHg, low: 0.0, high: 1.0, default: 0.5, description: second input}
  - {name: c, unit: "1", low: 0.5, high: 2.0, default: 1.0, description: a factor of yb}
  - {name: d, unit: "1", low: 0.0, high: 1.0, default: 0.5, description: unused, sampled: false}
outputs:
  - {name: ya, unit: mL, description: a}
  - {name: yb, unit: mmHg, description: b times c}
  - {name: sum, unit: "1", description: a + b}
  - {name: trace, unit: "1", description: the inputs a and b as a signal, size: 2}

# A tiny user model for the tests of metacirc.models.user: y = a + b*c, z = a*b, and a
# three-point signal s = (a, b, c). The simulators are in toy.py and program.py.
name: toy
title: Toy user model
inputs:
  - {name: a, unit: mL, low: -1.0, high: 1.0, default: 0.0, description: first input}
  - {name: b, unit: mmHg, low: 0.0, high: 2.0, default: 1.0, description: second input}
  - {name: c, unit: "1", low: 0.5, high: 2.0, default: 1.0, description: fixed factor, sampled: false}
outputs:
  - {name: y, unit: mL, description: a + b*c, range: [-3.0, 5.0]}
  - {name: z, unit: mL mmHg, description: a*b}
  - {name: s, unit: "1", description: the inputs as a signal, size: 3}
options:
  offset: 0.0

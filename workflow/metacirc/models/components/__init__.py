"""Building blocks of the 0D models, written once and shared by every model.

Each block is a small ``numba.njit`` function acting on one sample (scalars in, scalar
out), so that a model's right-hand side composes them inside its own per-sample code:

- :mod:`.vessels`: linear and quadratic resistances, compliant vessels, a distensible
  (pressure-dependent) resistance;
- :mod:`.valves`: a smooth diode valve;
- :mod:`.elastance`: the time-varying elastance chamber and its activation;
- :mod:`.fibre`: the single-fibre chamber (Model 2).

Units everywhere: pressure mmHg, volume mL, flow mL/s, time s, resistance mmHg·s/mL,
compliance mL/mmHg, elastance mmHg/mL.
"""

"""The simulator of the history-matching toy user model (hm_toy.yaml): ya = a, yb = b c,
sum = a + b, and the signal trace = (a, b); a run with a > 0.95 does not converge (a failed
run, kept with its status)."""

from __future__ import annotations

import numpy as np
import pandas as pd


def simulate(inputs: pd.DataFrame) -> pd.DataFrame:
    """Batched: a DataFrame of inputs (the sampled ones and d) -> the outputs and status."""
    a, b, c = (inputs[name].to_numpy(float) for name in ("a", "b", "c"))
    failed = a > 0.95
    table = pd.DataFrame({"ya": a, "yb": b * c, "sum": a + b, "trace_0": a, "trace_1": b},
                         index=inputs.index)
    table.loc[failed, ["ya", "yb", "sum", "trace_0", "trace_1"]] = np.nan
    table["status"] = np.where(failed, "not_converged", "ok")
    table["reason"] = np.where(failed, "a > 0.95 never converges", "")
    return table

"""Simulators of the toy user model (toy.yaml), well-behaved and misbehaving on purpose.

A sample "misbehaves" when its input a exceeds 0.5. pandas is imported only by the batched
functions, so that a worker process of the per-sample ones starts fast; the Model subclass
is in toy_model.py.
"""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd


def _table(inputs: pd.DataFrame) -> pd.DataFrame:
    import pandas as pd

    a, b, c = inputs["a"], inputs["b"], inputs["c"]
    return pd.DataFrame(
        {"y": a + b * c, "z": a * b, "s_0": a, "s_1": b, "s_2": c}, index=inputs.index
    )


def one(inputs: dict) -> dict:
    """Per sample: a dict of inputs in, a dict of outputs out (the signal as a list)."""
    a, b, c = inputs["a"], inputs["b"], inputs["c"]
    return {"y": a + b * c, "z": a * b, "s": [a, b, c]}


def one_numpy(inputs: dict) -> dict:
    """As :func:`one`, with numpy scalars and a numpy signal."""
    a, b, c = (np.float64(inputs[name]) for name in ("a", "b", "c"))
    return {"y": a + b * c, "z": np.float64(a * b), "s": np.array([a, b, c])}


def batched(inputs: pd.DataFrame) -> pd.DataFrame:
    return _table(inputs)


def batched_with_ids(inputs: pd.DataFrame) -> pd.DataFrame:
    """Rows reversed, a fresh index, matched back by sample_id."""
    table = _table(inputs).iloc[::-1].reset_index(drop=True)
    table["sample_id"] = inputs["sample_id"].to_numpy()[::-1]
    return table


def batched_raises(inputs: pd.DataFrame) -> pd.DataFrame:
    if (inputs["a"] > 0.5).any():
        raise ValueError("a is too large for this model")
    return _table(inputs)


def batched_drops(inputs: pd.DataFrame) -> pd.DataFrame:
    return _table(inputs)[inputs["a"] <= 0.5]


def batched_no_z(inputs: pd.DataFrame) -> pd.DataFrame:
    return _table(inputs).drop(columns="z")


def batched_extra(inputs: pd.DataFrame) -> pd.DataFrame:
    return _table(inputs).assign(debug=1.0)


def batched_strings(inputs: pd.DataFrame) -> pd.DataFrame:
    table = _table(inputs).astype({"z": object})
    table.loc[inputs["a"] > 0.5, "z"] = "oops"
    return table


def batched_nan(inputs: pd.DataFrame) -> pd.DataFrame:
    table = _table(inputs)
    table.loc[inputs["a"] > 0.5, "y"] = np.nan
    return table


def batched_status(inputs: pd.DataFrame) -> pd.DataFrame:
    table = _table(inputs)
    high = inputs["a"] > 0.5
    table["status"] = np.where(high, "not_converged", "ok")
    table["reason"] = np.where(high, "no periodic state after 3 cycles", "")
    return table


def batched_not_a_table(inputs: pd.DataFrame) -> list:
    return [1, 2, 3]


def one_raises(inputs: dict) -> dict:
    if inputs["a"] > 0.5:
        raise ValueError(f"a={inputs['a']:.3f} is too large")
    return one(inputs)


def one_no_z(inputs: dict) -> dict:
    out = one(inputs)
    if inputs["a"] > 0.5:
        del out["z"]
    return out


def one_string(inputs: dict) -> dict:
    out = one(inputs)
    if inputs["a"] > 0.5:
        out["y"] = "oops"
    return out


def one_nan(inputs: dict) -> dict:
    out = one(inputs)
    if inputs["a"] > 0.5:
        out["z"] = float("nan")
    return out


def one_short_signal(inputs: dict) -> dict:
    out = one(inputs)
    if inputs["a"] > 0.5:
        out["s"] = [1.0, 2.0]
    return out


def one_status(inputs: dict) -> dict:
    if inputs["a"] > 0.5:
        return {"status": "not_converged", "reason": "no periodic state after 3 cycles"}
    return one(inputs)


def one_extra(inputs: dict) -> dict:
    return {**one(inputs), "debug": 1.0}


def one_crashes(inputs: dict) -> dict:
    """Kills its own process (as a segfault would) on the misbehaving samples."""
    if inputs["a"] > 0.5:
        os._exit(3)
    return one(inputs)


def one_prints(inputs: dict) -> dict:
    print("chatty model output on stdout")
    return one(inputs)


def one_slow(inputs: dict) -> dict:
    time.sleep(0.002)
    return one(inputs)


def trivial(inputs: dict) -> dict:
    """Constant outputs: the per-sample route's overhead alone."""
    return {"y": 0.0, "z": 0.0, "s": [0.0, 0.0, 0.0]}


def trivial_batched(inputs: pd.DataFrame) -> pd.DataFrame:
    import pandas as pd

    zeros = np.zeros(len(inputs))
    return pd.DataFrame({"y": zeros, "z": zeros, "s_0": zeros, "s_1": zeros, "s_2": zeros},
                        index=inputs.index)


NOT_CALLABLE = 3

"""Run ModularCirc's Naghavi closed-loop model on every row of an input table.

Runs inside the example's own virtual environment (examples/naghavi/requirements.txt:
ModularCirc 0.3.0 needs numpy < 2), never in the workflow's; the workflow calls it as

    {python} examples/naghavi/naghavi_run.py INPUTS.csv OUTPUTS.csv

INPUTS.csv: sample_id and the 16 inputs of examples/naghavi/naghavi.yaml (any column order;
extra columns are ignored), one row a sample. OUTPUTS.csv (written to OUTPUTS.csv.tmp, then
renamed): sample_id, the four outputs, status, reason. A row that fails never stops the
others: a NaN or non-positive input is ``invalid_input``, a solve that does not become
periodic within the cycles is ``not_converged``, an exception in ModularCirc is
``simulation_error`` with its message as the reason.

The set-up follows AutoEmulate's cardiac case study: ModularCirc's NaghaviModel with its
default parameters, the 16 inputs set by name, Solver(method="LSODA") and its own
periodicity test (every pressure and volume within 1 % of the previous cycle). Time in
ModularCirc 0.3.0 is in ms: a 1,000 ms beat (60 bpm) in 1 ms steps, at most 30 cycles.
Outputs: the LV pressure's min, max, time mean and range over the last (converged) cycle,
in mmHg. Units of the inputs: resistance mmHg ms/mL, compliance mL/mmHg, elastance
mmHg/mL, volume mL, k_pas 1/mL.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

#: Input name in the parameter-space file -> (ModularCirc component, parameter).
INPUTS = {
    "ao_r": ("ao", "r"), "ao_c": ("ao", "c"),
    "art_r": ("art", "r"), "art_c": ("art", "c"),
    "ven_r": ("ven", "r"), "ven_c": ("ven", "c"),
    "av_r": ("av", "r"), "mv_r": ("mv", "r"),
    "la_e_pas": ("la", "E_pas"), "la_e_act": ("la", "E_act"),
    "la_v_ref": ("la", "v_ref"), "la_k_pas": ("la", "k_pas"),
    "lv_e_pas": ("lv", "E_pas"), "lv_e_act": ("lv", "E_act"),
    "lv_v_ref": ("lv", "v_ref"), "lv_k_pas": ("lv", "k_pas"),
}  # fmt: skip
OUTPUTS = ("lv_pressure_min", "lv_pressure_max", "lv_pressure_mean", "lv_pressure_range")


def time_setup(cycles: int, beat_ms: float, step_ms: float) -> dict:
    """ModularCirc's time set-up: ``cycles`` beats of ``beat_ms`` in steps of ``step_ms``."""
    return {"name": "metacirc", "ncycles": cycles, "tcycle": beat_ms, "dt": step_ms,
            "export_min": 1}


def simulate_row(values: dict[str, float], setup: dict) -> tuple[list[float], str, str]:
    """Simulate one sample; return the four outputs (mmHg), the status and the reason."""
    from ModularCirc.Models.NaghaviModel import NaghaviModel, NaghaviModelParameters
    from ModularCirc.Solver import Solver

    nan = [math.nan] * len(OUTPUTS)
    for name, value in values.items():
        if not math.isfinite(value):
            return nan, "invalid_input", f"input {name} is not a finite number"
        if value <= 0.0:
            return nan, "invalid_input", f"input {name} = {value:g} must be > 0"
    parameters = NaghaviModelParameters()
    for name, value in values.items():
        component, parameter = INPUTS[name]
        parameters._set_comp(component, [component], **{parameter: float(value)})
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = NaghaviModel(time_setup_dict=dict(setup), parobj=parameters,
                                 suppress_printing=True)
            solver = Solver(model=model)
            solver.setup(suppress_output=True, optimize_secondary_sv=False, method="LSODA")
            solver.solve()
    except Exception as error:  # ModularCirc raises anything; one sample's failure only
        return nan, "simulation_error", f"{type(error).__name__}: {error}".replace("\n", " ")
    if not solver.converged:
        return nan, "not_converged", (
            f"not periodic within {setup['ncycles']} cycles (ModularCirc's test: every "
            "pressure and volume within 1 % of the previous cycle)"
        )
    steps = round(setup["tcycle"] / setup["dt"])
    pressure = np.asarray(model.components["lv"].P, dtype=float)[-(steps + 1):]
    if pressure.size < steps + 1 or not np.isfinite(pressure).all():
        return nan, "non_finite", "the LV pressure of the last cycle is not finite"
    low, high = float(pressure.min()), float(pressure.max())
    mean = float((pressure.sum() - 0.5 * (pressure[0] + pressure[-1])) / steps)  # trapezoid
    return [low, high, mean, high - low], "ok", ""


def run_table(inputs: pd.DataFrame, setup: dict) -> pd.DataFrame:
    """Simulate every row of ``inputs``; the output table, one row per input row."""
    missing = [name for name in INPUTS if name not in inputs.columns]
    if missing:
        raise SystemExit(
            f"naghavi_run: the input table has no column(s) {missing}; it needs sample_id "
            f"and {list(INPUTS)}"
        )
    rows = []
    for _, row in inputs.iterrows():
        values = {name: float(row[name]) for name in INPUTS}
        outputs, status, reason = simulate_row(values, setup)
        rows.append([*outputs, status, reason])
    table = pd.DataFrame(rows, columns=[*OUTPUTS, "status", "reason"])
    if "sample_id" in inputs.columns:
        table.insert(0, "sample_id", inputs["sample_id"].to_numpy())
    return table


def write_atomically(table: pd.DataFrame, path: Path) -> None:
    """Write ``table`` as CSV to ``path.tmp``, then rename it to ``path``."""
    temporary = path.with_name(path.name + ".tmp")
    table.to_csv(temporary, index=False, float_format="%.17g")
    os.replace(temporary, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("inputs", type=Path, help="input table (CSV)")
    parser.add_argument("outputs", type=Path, help="output table to write (CSV)")
    parser.add_argument("--cycles", type=int, default=30, help="most cycles (default 30)")
    parser.add_argument("--beat-ms", type=float, default=1000.0, help="beat, ms (1000)")
    parser.add_argument("--step-ms", type=float, default=1.0, help="output step, ms (1)")
    args = parser.parse_args(argv)
    if args.cycles < 2 or args.beat_ms <= 0 or args.step_ms <= 0:
        parser.error("--cycles must be >= 2, --beat-ms and --step-ms > 0")
    if args.inputs.suffix == ".parquet":
        parser.error(f"{args.inputs}: only CSV tables are read (set format: csv in the study)")
    inputs = pd.read_csv(args.inputs)
    table = run_table(inputs, time_setup(args.cycles, args.beat_ms, args.step_ms))
    write_atomically(table, args.outputs)
    return 0


if __name__ == "__main__":
    sys.exit(main())

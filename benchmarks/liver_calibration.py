"""How well Model 1's calibrated patients meet their six targets, on the default design.

Reads the default study's simulations (``results/liver/simulations.parquet``; run
``make run`` first) and records, over the ok runs:

- the largest relative miss of each of the six pre-operative targets;
- the calibrated intrathoracic pressure: percentiles, the share below −8 and −5 mmHg,
  and a linear fit on the sampled inputs (its R² and the largest coefficients, in mmHg
  per standard deviation of each input), which says which input ranges drive it;
- the share of runs that a vena-cava-to-atrium resistance calibration could not have met
  (a target P_VC more than R_vc·CO below the heart's own, i.e. P_th < −R_vc·CO_m);
- for comparison, the one-quantity calibration (``mode: cardiac_output``) on a small
  Saltelli design: how far its vena cava pressure, and so every absolute pressure, sits
  from the target.

Usage: ``python benchmarks/liver_calibration.py``; writes
``benchmarks/results/liver_calibration.json``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.models import liver, load_model
from metacirc.sampling import saltelli_design
from record import record

REPO = Path(__file__).resolve().parents[1]
TARGETS = ("cardiac_output", "vena_cava_pressure", "mean_arterial_pressure",
           "portal_pressure", "hepatic_artery_flow", "portal_vein_flow")


def thoracic_fit(ok: pd.DataFrame, inputs: list[str]) -> dict[str, object]:
    """Linear fit of the intrathoracic pressure on the standardised inputs."""
    x = (ok[inputs] - ok[inputs].mean()) / ok[inputs].std()
    design = np.column_stack([np.ones(len(x)), x.to_numpy()])
    pressure = ok["intrathoracic_pressure_mmhg"].to_numpy()
    coef, *_ = np.linalg.lstsq(design, pressure, rcond=None)
    residual = pressure - design @ coef
    r2 = 1.0 - residual @ residual / np.sum((pressure - pressure.mean()) ** 2)
    order = np.argsort(-np.abs(coef[1:]))[:5]
    return {"r2": round(float(r2), 4),
            "mmhg_per_sd": {inputs[k]: round(float(coef[1 + k]), 2) for k in order}}


def one_quantity_offset(base_samples: int = 64, seed: int = 5) -> dict[str, float]:
    """|P_VC − P_VC,m| (mmHg) of the one-quantity calibration on a small design."""
    model = load_model("liver", options={"calibration": {"mode": "cardiac_output"}})
    design = saltelli_design(model.space, base_samples, False, seed)
    table = model.simulate(design.drop(columns="sample_id"))
    ok = (table["status"] == "ok").to_numpy()
    offset = np.abs(table["pre_vena_cava_pressure"] - design["target_vena_cava_pressure"])[ok]
    return {"runs": len(design), "ok": int(ok.sum()),
            "median": round(float(np.median(offset)), 3),
            "p90": round(float(np.percentile(offset, 90)), 3),
            "max": round(float(offset.max()), 3)}


def main() -> None:
    path = REPO / "results" / "liver" / "simulations.parquet"
    if not path.exists():
        raise SystemExit(f"{path} is missing: run `make run` first")
    table = pd.read_parquet(path)
    model = load_model("liver")
    ok = table[table["status"] == "ok"]
    pressure = ok["intrathoracic_pressure_mmhg"]
    r_vc = model.settings["resistances_mmhg_s_per_ml"]["vena_cava"]
    lowest_reachable = -r_vc * ok["target_cardiac_output"] * liver.ML_S_PER_L_MIN
    inputs = [p.name for p in model.space.sampled_inputs]
    record("liver_calibration", {
        "runs": len(table),
        "status_counts": table["status"].value_counts().to_dict(),
        "target_max_rel_miss": {
            name: float(f"{(ok[f'pre_{name}'] / ok[f'target_{name}'] - 1.0).abs().max():.2e}")
            for name in TARGETS},
        "intrathoracic_pressure_mmhg_p0_p1_p5_p50_p95_p99_p100": [
            round(float(v), 2) for v in np.percentile(pressure, [0, 1, 5, 50, 95, 99, 100])],
        "share_below_minus_8_mmhg": round(float((pressure < -8).mean()), 5),
        "share_below_minus_5_mmhg": round(float((pressure < -5).mean()), 5),
        "linear_fit_on_inputs": thoracic_fit(ok, inputs),
        "share_unreachable_by_a_vena_cava_resistance": round(
            float((pressure < lowest_reachable).mean()), 4),
        "one_quantity_vena_cava_offset_mmhg": one_quantity_offset(),
    })


if __name__ == "__main__":
    main()

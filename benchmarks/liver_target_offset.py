"""How far Model 1's pre-operative pressures sit from their targets away from the defaults.

Only the blood volume is calibrated (to the cardiac-output target), so the vena cava
pressure is set by each sample's heart, and every absolute pressure shifts by
P_VC − P_VC,m. This script measures that shift on a Saltelli (d+2)N design and writes
``benchmarks/results/liver_target_offset.json``.
Usage: ``python benchmarks/liver_target_offset.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from metacirc.models import load_model
from metacirc.sampling import saltelli_design
from record import record


def main(base_samples: int = 64, seed: int = 5) -> None:
    model = load_model("liver")
    design = saltelli_design(model.space, base_samples, False, seed)
    table = model.simulate(design.drop(columns="sample_id"))
    ok = (table["status"] == "ok").to_numpy()
    offset = (table["pre_vena_cava_pressure"] - design["target_vena_cava_pressure"])[ok]
    portal = (table["pre_portal_pressure"] - design["target_portal_pressure"])[ok]
    record(
        "liver_target_offset",
        {
            "runs": len(design),
            "ok": int(ok.sum()),
            "vena_cava_offset_mmhg_median_abs": round(float(np.median(np.abs(offset))), 3),
            "vena_cava_offset_mmhg_p90_abs": round(float(np.percentile(np.abs(offset), 90)), 3),
            "vena_cava_offset_mmhg_max_abs": round(float(np.abs(offset).max()), 3),
            "portal_minus_target_equals_offset_max_diff_mmhg": round(
                float(np.abs(portal - offset).max()), 4
            ),
        },
    )


if __name__ == "__main__":
    main()

"""The outcomes of the PAH patient's Potts shunt, and what Pant et al. 2022 report.

Per-sample outcomes (:func:`outcome_samples`: Qp:Qs after the shunt, the change of LV and
RV output in %) from pre- and post-intervention outputs of the 0D model or a metamodel,
their summaries (:func:`outcome_comparison`, :func:`patient_change`) and the reference
values (:data:`PANT_2022`); read by the patient UQ, the posterior and the history matching.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from metacirc.models.base import OK

#: What Pant et al. 2022 report for their patient after a 7.6 mm Potts shunt (aortic and
#: PA pressures then nearly equal): Qp:Qs, relative change of LV and RV output (%). A
#: comparison, not a target.
PANT_2022 = {"qp_qs_ratio": 0.72, "lv_output_change_percent": -16.0,
             "rv_output_change_percent": 18.0}


def outcome_samples(pre: pd.DataFrame, post: pd.DataFrame) -> pd.DataFrame:
    """Per-sample outcomes of the shunt: Qp:Qs after it, and the change of LV and RV output
    (%; at unchanged heart rate, the change of stroke volume) from ``pre`` to ``post``
    (rows aligned)."""
    return pd.DataFrame({
        "qp_qs_ratio": post["qp_qs_ratio"].to_numpy(float),
        "lv_output_change_percent": 100.0 * (post["lv_stroke_volume"].to_numpy(float)
                                             / pre["lv_stroke_volume"].to_numpy(float) - 1.0),
        "rv_output_change_percent": 100.0 * (post["rv_stroke_volume"].to_numpy(float)
                                             / pre["rv_stroke_volume"].to_numpy(float) - 1.0),
    })  # fmt: skip


def outcome_comparison(samples: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Median, 5 % and 95 % quantiles, mean and sd of every outcome, one row per (method,
    quantity); ``samples`` maps a method label to its :func:`outcome_samples`."""
    rows = []
    for method, table in samples.items():
        for quantity in table.columns:
            values = table[quantity].to_numpy(float)
            values = values[np.isfinite(values)]
            rows.append({"quantity": quantity, "method": method, "samples": values.size,
                         "median": float(np.median(values)) if values.size else np.nan,
                         "q05": float(np.quantile(values, 0.05)) if values.size else np.nan,
                         "q95": float(np.quantile(values, 0.95)) if values.size else np.nan,
                         "mean": float(values.mean()) if values.size else np.nan,
                         "sd": float(values.std(ddof=1)) if values.size > 1 else np.nan})
    return pd.DataFrame(rows).sort_values(["quantity", "method"], kind="stable",
                                          ignore_index=True)


def patient_change(pre: pd.DataFrame, post_0d: pd.DataFrame, post_nn: pd.DataFrame) -> pd.DataFrame:
    """The predicted change with the shunt beside Pant et al. 2022: Qp:Qs and the change of
    LV and RV output (at unchanged heart rate, the change of stroke volume), median and
    5–95 % range over the UQ samples (:func:`outcome_samples` of the 0D model's and the
    NN's post-intervention outputs; rows aligned)."""
    rows = []
    sources = {"0D": outcome_samples(pre, post_0d), "NN": outcome_samples(pre, post_nn)}
    for quantity in PANT_2022:
        for source, outcomes in sources.items():
            values = outcomes[quantity].to_numpy()
            rows.append({
                "quantity": quantity, "source": source,
                "median": float(np.median(values)),
                "q05": float(np.quantile(values, 0.05)),
                "q95": float(np.quantile(values, 0.95)),
                "pant_2022_7p6mm_shunt": PANT_2022[quantity],
            })  # fmt: skip
    return pd.DataFrame(rows)


def two_step_outcomes(predictions: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The two-step Monte Carlo's per-sample outcomes from ``patient_uq``'s predictions table
    (columns ``nn_*``, ``0d_*``, ``pre_0d_*``), rows whose 0D runs succeeded."""
    ok = ((predictions["0d_status"] == OK) & (predictions["pre_0d_status"] == OK)).to_numpy()
    pre = predictions.loc[ok].filter(like="pre_0d_").rename(columns=lambda c: c[7:])
    nn = predictions.loc[ok].filter(regex="^nn_").rename(columns=lambda c: c[3:])
    zero_d = predictions.loc[ok].filter(regex="^0d_").rename(columns=lambda c: c[3:])
    return {"two-step MC (NN)": outcome_samples(pre, nn),
            "two-step MC (0D)": outcome_samples(pre, zero_d)}

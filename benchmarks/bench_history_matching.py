"""History matching of the PAH patient on ``pah_pre``, then the patient's posterior on the last
wave's emulator and its predictive of the shunt on the 0D model, beside the full-design
posterior (emcee on the nn_ensemble of the 11,264-run Saltelli design of pah_pre).

For each configuration (``main``: waves of 200 runs, at most 1,000 runs; ``stretch``:
waves of 100 after 200, at most 500 runs; ``autoemulate_sigma``: ``main`` with AutoEmulate's
σ_obs = half-width/√3 in the implausibility; all three with the rules second-largest in
wave 1, largest from wave 2 on, threshold 3):

- per wave: runs, NROY share of the prior box, emulator sd ÷ observation sd inside NROY,
  the share of the wave's 0D runs non-implausible on all eight outputs and by the
  second-largest rule (and, for AutoEmulate's comparison, with its σ_obs = half-width/√3);
- the posterior on the last wave's emulator: R-hat, bulk and tail ESS per input, seconds;
- its predictive on the post-shunt 0D model (Qp:Qs, LV and RV output change: median, 5 %,
  95 %) beside the full-design posterior's, and the same draws reweighted by the 0D model's
  own likelihood at them (importance weights ``L_0D/L_emulator``; the pre-shunt 0D runs of
  the predictive give the 0D outputs): what the posterior would be without emulator error;
- wall and CPU seconds of history matching, posterior and predictive, and the load.

Usage: ``python benchmarks/bench_history_matching.py [--configs main stretch
autoemulate_sigma] [--steps N] [--walkers W] [--predictive-draws N] [--threads T] [--seed S]
[--more-seeds S ...]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from metacirc.analysis.history_matching import (
    HistoryMatchingSettings,
    MatchingProblem,
    history_match,
    zero_d_shares,
)
from metacirc.analysis.history_matching_posterior import (
    emulator_posterior,
    half_widths,
    patient_problem,
    shunt_predictive,
)
from metacirc.study.entries import build_model, model_settings
from metacirc.study.schema import validate_config
from metacirc.surrogates.threads import limit_threads
from record import record

REPO = Path(__file__).resolve().parents[1]

#: The full-design posterior of the README (emcee on the nn_ensemble of pah_pre's 11,264-run
#: Saltelli design; 256 draws on the 0D model with the shunt): median, 5 %, 95 %.
FULL_DESIGN = {
    "qp_qs_ratio": (0.823, 0.797, 0.847),
    "lv_output_change_percent": (-9.5, -12.0, -7.6),
    "rv_output_change_percent": (10.0, 6.5, 14.1),
}
#: AutoEmulate 2.1.2's case-study recipe on the same patient (issue 20).
AUTOEMULATE = {"runs": 1000, "nroy_share": 0.0026, "last_wave_nonimplausible_all": 0.51,
               "last_wave_nonimplausible_second_max": 0.83, "minutes_2_cores": 10}
#: The targets (issue 20, item 5).
TARGETS = {"max_runs": 1000, "stretch_runs": 500, "last_wave_nonimplausible_all": 0.90,
           "r_hat_max": 1.01, "ess_bulk_min": 1000, "qp_qs_median": 0.005,
           "change_median_points": 1.0, "width_relative": 0.15, "seconds": 300}
CONFIGS = {
    "main": {"initial_runs": 200, "runs_per_wave": 200, "max_waves": 5,
             "rule": ["second_max", "max"]},
    "stretch": {"initial_runs": 200, "runs_per_wave": 100, "max_waves": 4,
                "rule": ["second_max", "max"]},
    # main with AutoEmulate's σ_obs (the sd of the uniform error, half-width/√3)
    "autoemulate_sigma": {"initial_runs": 200, "runs_per_wave": 200, "max_waves": 5,
                          "rule": ["second_max", "max"], "observation_sd_scale": 3**-0.5},
}
WAVE_COLUMNS = ["wave", "runs", "runs_before", "training_runs", "rule", "threshold",
                "nroy_share", "nroy_share_max", "nroy_share_second_max", "candidates",
                "cloud_points", "sd_ratio", "nonimplausible_all_0d", "nonimplausible_rule_0d",
                "failed_runs", "emulator_seconds", "propose_seconds", "simulate_seconds",
                "stop_reason"]


def gaussian_log_likelihood(outputs: np.ndarray, sd: np.ndarray, problem: MatchingProblem,
                            half: np.ndarray) -> np.ndarray:
    """The posterior's Gaussian log-likelihood (constants dropped) at outputs ``(B, m)`` with
    emulator sds ``sd`` (0 for the 0D model's own outputs)."""
    width = np.sqrt(half**2 + np.square(sd))
    return -0.5 * np.sum(((outputs - problem.observed) / width) ** 2, axis=1) - np.sum(
        np.log(width) * np.ones_like(outputs), axis=1)


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order]) - 0.5 * weights[order]
    return float(np.interp(q * weights.sum(), cumulative, values[order]))


def run_config(name: str, overrides: dict[str, Any], config: dict[str, Any],
               args: argparse.Namespace) -> dict[str, Any]:
    uq = config["uq"]
    pre = build_model(model_settings(config, uq["pre_model"]), threads=args.threads)
    post = build_model(model_settings(config, uq["post_model"]), threads=args.threads)
    settings = HistoryMatchingSettings.from_dict({**overrides, "seed": args.seed})
    problem, fixed = patient_problem(uq, pre.space, settings.observation_sd_scale)
    half_width_problem, _ = patient_problem(uq, pre.space)
    autoemulate_problem, _ = patient_problem(uq, pre.space, scale=1.0 / np.sqrt(3.0))
    outputs = list(problem.output_names)

    def simulate(design: pd.DataFrame) -> pd.DataFrame:
        return pre.simulate(design.assign(**fixed))[[*outputs, "status", "reason"]]

    print(f"== {name}: {settings}", flush=True)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    matched = history_match(
        simulate, problem, settings,
        progress=lambda row: print({k: row[k] for k in ("wave", "runs", "nroy_share",
                                                        "sd_ratio", "nonimplausible_all_0d",
                                                        "stop_reason")}, flush=True))
    wall1, cpu1 = time.perf_counter(), time.process_time()
    half = half_widths(uq, problem)
    nroy = matched.final.nroy[list(problem.input_names)].to_numpy(float)
    found = emulator_posterior(
        matched.final.emulator, half,
        {**config["posterior"], "walkers": args.walkers, "steps": args.steps,
         "burn_in": args.burn_in, "thin": args.thin}, seed=args.seed, nroy=nroy)
    wall2, cpu2 = time.perf_counter(), time.process_time()
    predictive = shunt_predictive(found.draws, pre, post, fixed, uq["intervention"],
                                  args.predictive_draws)
    wall3, cpu3 = time.perf_counter(), time.process_time()

    # the same draws reweighted by the 0D model's own likelihood (pre-shunt runs)
    draws_x = predictive.samples[list(problem.input_names)].to_numpy(float)
    pre_0d = predictive.pre
    ok = predictive.samples["ok"].to_numpy()
    mean, sd = matched.final.emulator.predict(draws_x)
    log_w = (gaussian_log_likelihood(pre_0d[outputs].to_numpy(float), np.zeros_like(sd),
                                     problem, half)
             - gaussian_log_likelihood(mean, sd, problem, half))
    weights = np.where(ok, np.exp(log_w - np.max(log_w[ok])), 0.0)
    weight_ess = float(weights.sum() ** 2 / np.sum(weights**2))

    waves = matched.waves
    last = waves[waves["runs"] > 0].iloc[-1]
    last_runs = matched.runs[matched.runs["wave"] == last["wave"]]
    last_y = last_runs[outputs].to_numpy(float)
    shares = {label: zero_d_shares(last_y, last_runs["status"], which, 3.0, "second_max")
              for label, which in (("own_sigma", problem), ("half_width_sigma",
                                                             half_width_problem),
                                   ("autoemulate_sigma", autoemulate_problem))}
    diagnostics = found.diagnostics.set_index("parameter")
    summary = predictive.summary.set_index("quantity")
    comparison = {}
    for quantity, (median, q05, q95) in FULL_DESIGN.items():
        row = summary.loc[quantity]
        values = predictive.samples.loc[ok, quantity].to_numpy(float)
        width, reference_width = float(row["q95"] - row["q05"]), q95 - q05
        comparison[quantity] = {
            "median": round(float(row["median"]), 4), "q05": round(float(row["q05"]), 4),
            "q95": round(float(row["q95"]), 4), "full_design": [median, q05, q95],
            "median_difference": round(float(row["median"]) - median, 4),
            "width": round(width, 4), "full_design_width": round(reference_width, 4),
            "width_relative_difference": round(width / reference_width - 1.0, 4),
            "zero_d_reweighted": [round(weighted_quantile(values, weights[ok], q), 4)
                                  for q in (0.5, 0.05, 0.95)],
        }
    n_runs = len(matched.runs)
    targets = {
        "runs_within_1000": n_runs <= TARGETS["max_runs"],
        "runs_within_500_stretch": n_runs <= TARGETS["stretch_runs"],
        "last_wave_nonimplausible_all_ge_90_percent":
            bool(last["nonimplausible_all_0d"] >= TARGETS["last_wave_nonimplausible_all"]),
        "r_hat_le_1_01": bool((diagnostics["r_hat"] <= TARGETS["r_hat_max"]).all()),
        "ess_bulk_ge_1000": bool((diagnostics["ess_bulk"] >= TARGETS["ess_bulk_min"]).all()),
        "qp_qs_median_within_0_005":
            abs(comparison["qp_qs_ratio"]["median_difference"]) <= TARGETS["qp_qs_median"],
        "lv_rv_median_within_1_point": all(
            abs(comparison[q]["median_difference"]) <= TARGETS["change_median_points"]
            for q in ("lv_output_change_percent", "rv_output_change_percent")),
        "widths_within_15_percent": all(
            abs(c["width_relative_difference"]) <= TARGETS["width_relative"]
            for c in comparison.values()),
        "total_within_5_minutes": (wall3 - wall0) <= TARGETS["seconds"],
    }
    waves_out = waves[WAVE_COLUMNS].replace({np.nan: None}).to_dict(orient="records")
    for row in waves_out:
        for key, value in row.items():
            if isinstance(value, float):
                row[key] = round(value, 6)
    return {
        "settings": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in settings.__dict__.items()},
        "runs": n_runs, "failed_runs": int((matched.runs["status"] != "ok").sum()),
        "stop_reason": matched.stop_reason,
        "waves": waves_out,
        "final_nroy_share": round(float(waves.iloc[-1]["nroy_share"]), 6),
        "final_sd_ratio": round(float(waves.iloc[-1]["sd_ratio"]), 6),
        "last_wave": int(last["wave"]),
        "last_wave_nonimplausible_all": float(last["nonimplausible_all_0d"]),
        "last_wave_nonimplausible_second_max": shares["own_sigma"]["nonimplausible_rule"],
        "last_wave_shares_by_sigma": {  # at threshold 3; own: this configuration's σ_obs
            label: {"all": v["nonimplausible_all"], "second_max": v["nonimplausible_rule"]}
            for label, v in shares.items()},
        "posterior": {
            "walkers": args.walkers, "steps": args.steps, "burn_in": args.burn_in,
            "thin": args.thin, "draws": len(found.draws),
            "acceptance_mean": round(float(found.result.acceptance.mean()), 4),
            "sampler_seconds": round(found.result.seconds, 2),
            "seconds": round(wall2 - wall1, 2),
            "r_hat": {k: round(float(v), 5) for k, v in diagnostics["r_hat"].items()},
            "ess_bulk": {k: round(float(v)) for k, v in diagnostics["ess_bulk"].items()},
            "ess_tail": {k: round(float(v)) for k, v in diagnostics["ess_tail"].items()},
            "r_hat_max": round(float(diagnostics["r_hat"].max()), 5),
            "ess_bulk_min": round(float(diagnostics["ess_bulk"].min())),
            "emulator_sd_ratio_at_draws": {k: round(v, 4)
                                           for k, v in found.emulator_sd_ratio.items()},
        },
        "predictive": {"draws": len(predictive.samples), "ok": int(ok.sum()),
                       "seconds": round(predictive.seconds, 2),
                       "zero_d_reweighting_ess": round(weight_ess, 1),
                       "outcomes": comparison},
        "seconds": {"history_matching_wall": round(wall1 - wall0, 2),
                    "history_matching_cpu": round(cpu1 - cpu0, 2),
                    "posterior_wall": round(wall2 - wall1, 2),
                    "posterior_cpu": round(cpu2 - cpu1, 2),
                    "predictive_wall": round(wall3 - wall2, 2),
                    "predictive_cpu": round(cpu3 - cpu2, 2),
                    "total_wall": round(wall3 - wall0, 2),
                    "total_cpu": round(cpu3 - cpu0, 2)},
        "targets": targets,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--walkers", type=int, default=20)
    parser.add_argument("--steps", type=int, default=25000)
    parser.add_argument("--burn-in", type=int, default=1000)
    parser.add_argument("--thin", type=int, default=20)
    parser.add_argument("--predictive-draws", type=int, default=512)
    parser.add_argument("--threads", type=int, default=2,
                        help="threads of the 0D model (BLAS runs on one)")
    parser.add_argument("--seed", type=int, default=20240917)
    parser.add_argument("--more-seeds", type=int, nargs="*", default=[],
                        help="also run the configurations on these seeds (a summary each)")
    args = parser.parse_args()
    limit_threads(1)
    config = validate_config(yaml.safe_load((REPO / "config" / "config.yaml").read_text()))
    load_before = os.getloadavg()
    measurements: dict[str, Any] = {
        "command": "python benchmarks/bench_history_matching.py " + " ".join(sys.argv[1:]),
        "model": config["uq"]["pre_model"], "post_model": config["uq"]["post_model"],
        "full_design_posterior": {"runs": 11264, **{k: list(v) for k, v in FULL_DESIGN.items()}},
        "autoemulate_2_1_2": AUTOEMULATE, "targets": TARGETS,
        "threads_0d": args.threads, "blas_threads": 1,
    }  # fmt: skip
    for name in args.configs:
        measurements[name] = run_config(name, CONFIGS[name], config, args)
    for seed in args.more_seeds:  # robustness: the same configurations on other seeds
        for name in args.configs:
            found = run_config(name, CONFIGS[name], config,
                               argparse.Namespace(**{**vars(args), "seed": seed}))
            measurements.setdefault("other_seeds", {}).setdefault(str(seed), {})[name] = {
                "runs": found["runs"], "stop_reason": found["stop_reason"],
                "final_nroy_share": found["final_nroy_share"],
                "last_wave_nonimplausible_all": found["last_wave_nonimplausible_all"],
                "r_hat_max": found["posterior"]["r_hat_max"],
                "ess_bulk_min": found["posterior"]["ess_bulk_min"],
                "outcomes": {q: {k: o[k] for k in ("median", "q05", "q95",
                                                   "median_difference",
                                                   "width_relative_difference")}
                             for q, o in found["predictive"]["outcomes"].items()},
                "total_wall": found["seconds"]["total_wall"],
                "targets_missed": [k for k, v in found["targets"].items() if not v],
            }  # fmt: skip
    measurements["load_average_before_after"] = [round(load_before[0], 2),
                                                 round(os.getloadavg()[0], 2)]
    record("bench_history_matching", measurements)


if __name__ == "__main__":
    main()

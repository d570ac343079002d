"""Rule history_matching: the waves of the section's target, the posterior on the last wave's
emulator, and its 0D predictive (the shunt's outcomes for the PAH patient, the matched
outputs for another entry)."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import numba
from metacirc.io import write_json, write_table
from metacirc.plots.history_matching import plot_nroy_pairs, plot_outputs_by_wave
from metacirc.stages.history_matching import last_wave_share, match_entry, match_patient
from metacirc.study.entries import NOT_WAVE_KEYS, build_model, settings_from_dict
from metacirc.surrogates.threads import limit_threads

# BLAS at one thread (the GP solves give the same numbers whatever the job's threads); a
# user model's samples run side by side on the job's threads
limit_threads(1)
numba.set_num_threads(min(snakemake.threads, numba.config.NUMBA_NUM_THREADS))
params = snakemake.params
pre = build_model(settings_from_dict(params.pre), snakemake.threads)
section = {k: v for k, v in params.section.items() if k not in NOT_WAVE_KEYS}
posterior = {**params.posterior, **params.section["posterior"]}
patient = not hasattr(params, "target")  # another entry's rule params carry its target
if patient:
    post = build_model(settings_from_dict(params.post), snakemake.threads)
    found = match_patient(pre, post, params.uq, section, posterior, params.seed, log)
else:
    found = match_entry(pre, params.target, section, posterior, params.seed, log)
if hasattr(pre, "close"):  # a user model's worker processes
    pre.close()
out = snakemake.output
write_table(found.waves, out.waves)
write_table(found.runs, out.runs)
write_table(found.nroy, out.nroy)
write_table(found.measurements, out.measurements)
write_table(found.draws, out.draws)
write_table(found.diagnostics, out.diagnostics)
write_table(found.predictive, out.predictive)
write_table(found.summary, out.summary)
timing = {**{k: round(v, 3) for k, v in found.seconds.items()}, "runs": len(found.runs),
          "stop_reason": found.stop_reason,
          "last_wave_nonimplausible_all": last_wave_share(found.waves)}
if not patient:
    timing["predictive_nonimplausible_all"] = found.predictive_nonimplausible
write_json(timing, out.timing)
log.info("%d runs, stopped: %s; posterior diagnostics:\n%s\npredictive:\n%s", len(found.runs),
         found.stop_reason, found.diagnostics.to_string(), found.summary.to_string())
inputs = [name for name in found.draws.columns if name in found.runs.columns]
bounds = {p.name: (p.low, p.high) for p in pre.space.sampled_inputs}
plot_nroy_pairs(found.runs, inputs, bounds, out.pairs)
threshold = section["threshold"]
plot_outputs_by_wave(found.runs, found.measurements,
                     threshold[-1] if isinstance(threshold, list) else threshold, out.outputs)

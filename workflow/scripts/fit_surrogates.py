"""Rule fit_surrogates: one method's training-size sweep on one model, assessed on the test set
and on the held-out design rows (metrics and, apart, the fit and predict times)."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import json

from metacirc.io import read_table, write_json, write_table
from metacirc.stages.fit_surrogates import run_sweep
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
model_key, method = snakemake.wildcards.entry, snakemake.wildcards.method
model = build_model(settings_from_dict(snakemake.params.settings))
sweep = snakemake.params.sweep
sizes = json.loads(open(snakemake.input.sizes).read())["training_sizes"]
log.info("%s on %s: sizes %s, %d threads", method, model_key, sizes, snakemake.threads)
result = run_sweep(
    model.space,
    method,
    read_table(snakemake.input.train),
    read_table(snakemake.input.test),
    sizes,
    sweep["overrides"],
    lambda n: derive_seed(sweep["seed"], "surrogate", model_key, method, str(n)),
    snakemake.output.surrogates,
    threads=snakemake.threads,
    times_s=getattr(model, "sample_times_s", None),
    design_test=read_table(snakemake.input.design_test),
)
write_json(result.summary(), f"{snakemake.output.surrogates}/sweep.json")
write_table(result.metrics, snakemake.output.metrics)
write_table(result.design_metrics, snakemake.output.design_metrics)
write_table(result.timings, snakemake.output.timings)

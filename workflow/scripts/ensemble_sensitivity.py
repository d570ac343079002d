"""Rule ensemble_sensitivity: Sobol' indices of every member of the NN ensemble, their
interval per (output, input), and the share that holds the 0D model's ST."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import json
from pathlib import Path

from metacirc.io import read_table, write_json, write_table
from metacirc.plots.emulator_uncertainty import plot_ensemble_sobol
from metacirc.stages.ensemble_sensitivity import ensemble_sensitivity
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
model = build_model(settings_from_dict(snakemake.params.settings))
options = snakemake.params.sensitivity
ensemble = load_largest(snakemake.input.ensemble, snakemake.threads)
sobol = read_table(snakemake.input.sobol)
scalars = [o.name for o in model.space.scalar_outputs]
result = ensemble_sensitivity(model.space.salib_problem(), scalars, ensemble.members,
                              sobol[sobol["source"] == "0d"], options, options["seed"])
blocks = json.loads(Path(snakemake.input.blocks).read_text())
write_table(result.table, snakemake.output.table)
write_json(
    {**result.summary, "n_train": ensemble.n_train,
     "blocks_total": blocks.get("blocks_total"), "blocks_dropped": blocks.get("blocks_dropped")},
    snakemake.output.summary,
)
plot_ensemble_sobol(result.table, snakemake.wildcards.entry, snakemake.output.figure)

"""Rule design_efficiency: runs against accuracy of one study entry (issue 20, item 4)."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import numba
from metacirc.design_efficiency import EfficiencySettings, design_efficiency, plot_efficiency
from metacirc.io import read_table, write_table
from metacirc.sampling import saltelli_design
from metacirc.simulation import simulate_design
from metacirc.splitting import independent_test_rows
from metacirc.study.entries import build_model, settings_from_dict, simulation_batch_size
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads

# the fits and proposals on one thread (bit for bit); the 0D runs on the job's threads
limit_threads(1)
configure_tensorflow(1)
numba.set_num_threads(min(snakemake.threads, numba.config.NUMBA_NUM_THREADS))
entry = snakemake.wildcards.entry
params = snakemake.params.efficiency
settings = settings_from_dict(snakemake.params.settings)
model = build_model(settings, snakemake.threads)
space = model.space.with_ranges(settings.filter_ranges)
batch_size = simulation_batch_size(snakemake.config)
if getattr(model, "runs_whole_shard", False):  # a program called once per design
    batch_size = 1 << 30
test = independent_test_rows(read_table(snakemake.input.test_dataset), params["train_on"])
efficiency = EfficiencySettings.from_config(params["settings"])
saltelli = None
if "saltelli" in efficiency.schemes:  # the entry's own runs where its design is Saltelli
    if "saltelli_runs" in snakemake.input.keys():
        saltelli = read_table(snakemake.input.saltelli_runs)
    else:
        saltelli = saltelli_design(space, settings.base_samples, settings.second_order,
                                   settings.sampling_seed)
log.info("%s: sizes %s, %d seeds, schemes %s, %d test rows, at most %d new 0D runs", entry,
         list(efficiency.sizes), efficiency.seeds, list(efficiency.schemes), len(test),
         efficiency.runs())
try:
    result = design_efficiency(
        space, lambda design: simulate_design(model, design, batch_size, label=entry), test,
        efficiency, params["seed"], params["labels"], saltelli, params["train_on"],
        params["overrides"], threads=1, log=log.info)
finally:
    if hasattr(model, "close"):  # a user model's worker processes
        model.close()
log.info("%d new 0D runs; seconds %s", result.simulated_runs, result.seconds)
write_table(result.table, snakemake.output.table)
write_table(result.per_seed.drop(columns=["q2", "p99"]), snakemake.output.per_seed)
plot_efficiency(result.table, snakemake.output.figure,
                f"{entry}: the study's NN against the 0D runs of its design "
                f"(test set of {len(test)} rows)")

"""Rule simulate_shard: simulate one shard of a model's design."""

import numba
from metacirc.io import read_table, write_table
from metacirc.rule_logging import log_to
from metacirc.simulation import simulate_design
from metacirc.study.entries import build_model, settings_from_dict, simulation_batch_size

log = log_to(snakemake.log[0])
numba.set_num_threads(min(snakemake.threads, numba.config.NUMBA_NUM_THREADS))
settings = settings_from_dict(snakemake.params.settings)
shard = read_table(snakemake.input.design)
label = f"{settings.name} shard {snakemake.wildcards.scatteritem}"
log.info("%s: %d samples, %d threads", label, len(shard), snakemake.threads)
# the batch size is a performance knob, not a rule param: changing it reruns nothing
batch_size = simulation_batch_size(snakemake.config)
# a user model runs its per-sample workers or program calls on the job's threads
model = build_model(settings, snakemake.threads)
if getattr(model, "runs_whole_shard", False):  # a program called once per shard (or chunk)
    batch_size = max(len(shard), 1)
table = simulate_design(model, shard, batch_size, label=label)
if hasattr(model, "close"):  # a user model's worker processes
    model.close()
write_table(table, snakemake.output[0])

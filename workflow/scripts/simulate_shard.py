"""Rule simulate_shard: simulate one shard of a model's design."""

import numba
from metacirc.config import build_model, settings_from_dict, simulation_batch_size
from metacirc.io import read_table, write_table
from metacirc.rule_logging import log_to
from metacirc.simulation import simulate_design

log = log_to(snakemake.log[0])
numba.set_num_threads(snakemake.threads)
settings = settings_from_dict(snakemake.params.settings)
shard = read_table(snakemake.input.design)
label = f"{settings.name} shard {snakemake.wildcards.scatteritem}"
log.info("%s: %d samples, %d threads", label, len(shard), snakemake.threads)
# the batch size is a performance knob, not a rule param: changing it reruns nothing
batch_size = simulation_batch_size(snakemake.config)
table = simulate_design(build_model(settings), shard, batch_size, label=label)
write_table(table, snakemake.output[0])

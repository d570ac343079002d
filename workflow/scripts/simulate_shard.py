"""Rule simulate_shard: simulate one shard of a model's design."""

import numba

from metacirc.config import build_model, settings_from_dict
from metacirc.io import read_table, write_table
from metacirc.rule_logging import log_to
from metacirc.simulation import parse_scatteritem, shard_rows, simulate_design

log = log_to(snakemake.log[0])
numba.set_num_threads(snakemake.threads)
settings = settings_from_dict(snakemake.params.settings)
index, count = parse_scatteritem(snakemake.wildcards.scatteritem)
design = read_table(snakemake.input.design)
shard = design.iloc[shard_rows(len(design), index, count)]
log.info("%s shard %d of %d: rows %d", settings.name, index, count, len(shard))
table = simulate_design(
    build_model(settings), shard, snakemake.params.batch_size, label=f"{settings.name} shard {index}/{count}"
)
write_table(table, snakemake.output[0])

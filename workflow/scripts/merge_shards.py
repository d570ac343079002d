"""Rule merge_shards: one table of all simulations of a model, and its status counts."""

from metacirc.io import read_table, write_table
from metacirc.rule_logging import log_to
from metacirc.simulation import merge_shards, status_counts

log = log_to(snakemake.log[0])
table = merge_shards([read_table(path) for path in snakemake.input])
counts = status_counts(table)
log.info("merged %d runs:\n%s", len(table), counts.to_string(index=False))
write_table(table, snakemake.output.simulations)
write_table(counts, snakemake.output.status)

"""Rule scatter_design: cut a model's design into contiguous shards, one file each."""

from metacirc.io import read_table, write_table
from metacirc.rule_logging import log_to
from metacirc.simulation import parse_scatteritem, shard_rows

log = log_to(snakemake.log[0])
design = read_table(snakemake.input.design)
for path in snakemake.output:
    index, count = parse_scatteritem(path.rsplit("/", 1)[-1].removesuffix(".design.parquet"))
    shard = design.iloc[shard_rows(len(design), index, count)]
    log.info("shard %d of %d: %d rows", index, count, len(shard))
    write_table(shard, path)

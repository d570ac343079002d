"""Rule compare_history_matching: the history-matched posterior's predictive beside the
full-design posterior's."""

from metacirc.io import read_table, write_table
from metacirc.rule_logging import log_to
from metacirc.stages.history_matching import beside_full_design

log = log_to(snakemake.log[0])
full = read_table(snakemake.input.full_design[0]) if snakemake.input.full_design else None
runs = len(read_table(snakemake.input.runs))
table = beside_full_design(read_table(snakemake.input.summary), full, runs,
                           snakemake.params.design_runs)
log.info("history matching (%d 0D runs) beside the full design:\n%s", runs, table.to_string())
write_table(table, snakemake.output.comparison)

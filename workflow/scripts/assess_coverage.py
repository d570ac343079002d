"""Rule assess_coverage: test-set coverage of the predictive intervals of every method with
a predictive std (NN ensemble, GP), before and after the calibration of its spread, and the
reliability figure."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

from pathlib import Path

import numpy as np
from metacirc.io import read_table, write_table
from metacirc.plots.emulator_uncertainty import plot_reliability
from metacirc.stages.assess_coverage import LEVELS, assess_coverage, coverage_summary
from metacirc.surrogates.registry import METHODS
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.threads import limit_threads

#: the reliability figure's levels (the table keeps the issue's 50/90/95 %)
FIGURE_LEVELS = (*tuple(np.round(np.arange(0.05, 1.0, 0.05), 2)), 0.99)

limit_threads(snakemake.threads)
entry = snakemake.wildcards.entry
surrogates = {Path(f).name: load_largest(f, snakemake.threads) for f in snakemake.input.surrogates}
train, test = read_table(snakemake.input.train), read_table(snakemake.input.test)
levels = sorted({*LEVELS, *FIGURE_LEVELS})
every_level = assess_coverage(surrogates, train, test, levels)  # one prediction per method
table = every_level[np.isclose(every_level["level"].to_numpy()[:, None], LEVELS).any(axis=1)]
write_table(table.reset_index(drop=True), snakemake.output.table)
summary = coverage_summary(table)
write_table(summary, snakemake.output.summary)
log.info("90 %% coverage per method:\n%s", summary.to_string())
labels = {name: method.label or name for name, method in METHODS.items()}
plot_reliability(every_level, entry, labels, snakemake.output.figure)

"""Rule morris_screening: Morris screening of one model variant's full parameter set."""

import dataclasses

import numba
from metacirc.analysis.morris import MorrisSettings, morris_screening
from metacirc.io import write_table
from metacirc.plots.morris import plot_morris_ranking
from metacirc.rule_logging import log_to
from metacirc.study.entries import build_model, settings_from_dict, simulation_batch_size

log = log_to(snakemake.log[0])
numba.set_num_threads(snakemake.threads)
variant = snakemake.wildcards.variant
settings = dataclasses.replace(settings_from_dict(snakemake.params.settings), variant=variant)
screening = MorrisSettings(**snakemake.params.morris)
result = morris_screening(build_model(settings), screening,
                          simulation_batch_size(snakemake.config))
log.info("%d of %d trajectories used; failed runs %s", result.trajectories_used,
         result.trajectories_total, result.dropped_reasons)
write_table(result.table, snakemake.output.ranking)
title = (f"Morris screening of {settings.name}/{variant}: {result.trajectories_used} of "
         f"{result.trajectories_total} trajectories, {screening.levels} levels, "
         f"seed {screening.seed}")
plot_morris_ranking(result.table, snakemake.output.figure, title)

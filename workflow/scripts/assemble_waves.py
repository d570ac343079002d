"""Rule assemble_waves: an adaptive entry's design, simulations and waves from its waves."""

import json
from pathlib import Path

from metacirc.adaptive import AdaptiveSettings, assemble_waves
from metacirc.io import read_table, write_json, write_table
from metacirc.plots.adaptive import plot_waves
from metacirc.rule_logging import log_to
from metacirc.sampling import design_metadata
from metacirc.simulation import status_counts
from metacirc.study.entries import build_model, settings_from_dict

log = log_to(snakemake.log[0])
settings = settings_from_dict(snakemake.params.settings)
space = build_model(settings).space
adaptive = AdaptiveSettings.from_config(settings.adaptive)
design, simulations, waves = assemble_waves(
    [read_table(path) for path in snakemake.input.designs],
    [read_table(path) for path in snakemake.input.simulations],
    [json.loads(Path(path).read_text()) for path in snakemake.input.summaries],
)
log.info("%d runs in %d waves:\n%s", len(design), len(waves), waves.to_string(index=False))
write_table(design, snakemake.output.design)
write_table(simulations, snakemake.output.simulations)
write_table(status_counts(simulations), snakemake.output.status)
write_table(waves, snakemake.output.waves)
metadata = design_metadata(space, settings.base_samples, settings.second_order,
                           settings.sampling_seed, settings.variant, "adaptive", len(design))
write_json({**metadata, "adaptive": settings.adaptive, "waves": len(waves),
            "stopped_early": bool(waves["stopped"].any())}, snakemake.output.metadata)
plot_waves(waves, adaptive.target, settings.name, snakemake.output.figure)

"""Rule sample_design: the Saltelli design of one model."""

from metacirc.config import build_model, settings_from_dict
from metacirc.io import write_json, write_table
from metacirc.rule_logging import log_to
from metacirc.sampling import design_metadata, saltelli_design

log = log_to(snakemake.log[0])
settings = settings_from_dict(snakemake.params.settings)
space = build_model(settings).space
design = saltelli_design(
    space, settings.base_samples, settings.second_order, settings.sampling_seed
)
log.info("%s: %d runs over %d inputs", settings.name, len(design), len(space.sampled_inputs))
write_table(design, snakemake.output.design)
write_json(
    design_metadata(
        space,
        settings.base_samples,
        settings.second_order,
        settings.sampling_seed,
        settings.variant,
    ),
    snakemake.output.metadata,
)

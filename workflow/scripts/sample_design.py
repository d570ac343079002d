"""Rule sample_design: the design of one study entry (saltelli, sobol or lhs)."""

from metacirc.io import write_json, write_table
from metacirc.rule_logging import log_to
from metacirc.sampling import design_metadata, study_design
from metacirc.study.entries import build_model, settings_from_dict

log = log_to(snakemake.log[0])
settings = settings_from_dict(snakemake.params.settings)
space = build_model(settings).space
design = study_design(space, settings.design_scheme, settings.base_samples,
                      settings.second_order, settings.design_runs, settings.sampling_seed)
log.info("%s: %d %s runs over %d inputs", settings.name, len(design), settings.design_scheme,
         len(space.sampled_inputs))
write_table(design, snakemake.output.design)
write_json(
    design_metadata(space, settings.base_samples, settings.second_order,
                    settings.sampling_seed, settings.variant, settings.design_scheme,
                    settings.design_runs),
    snakemake.output.metadata,
)

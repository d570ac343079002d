"""Rule sample_test_design: the independent test set's design of one study entry."""

from metacirc.io import write_json, write_table
from metacirc.rule_logging import log_to
from metacirc.sampling import design_metadata, point_set_design
from metacirc.study.entries import build_model, settings_from_dict

log = log_to(snakemake.log[0])
settings = settings_from_dict(snakemake.params.settings)
space = build_model(settings).space
scheme = settings.test_design["scheme"]
runs = settings.test_runs(len(space.sampled_inputs), snakemake.params.test_fraction)
design = point_set_design(space, scheme, runs, settings.test_seed)
log.info("%s test set: %d %s runs over %d inputs", settings.name, len(design), scheme,
         len(space.sampled_inputs))
write_table(design, snakemake.output.design)
write_json(
    {**design_metadata(space, settings.base_samples, settings.second_order, settings.test_seed,
                       settings.variant, scheme, runs), "role": "independent test set"},
    snakemake.output.metadata,
)

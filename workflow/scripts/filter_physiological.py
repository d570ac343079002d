"""Rule filter_physiological: flag physiological samples, report what each range removed."""

from metacirc.filtering import apply_filter
from metacirc.io import read_table, write_table
from metacirc.plots.filter import plot_filter_report
from metacirc.rule_logging import log_to
from metacirc.study.entries import build_model, settings_from_dict

log = log_to(snakemake.log[0])
settings = settings_from_dict(snakemake.params.settings)
space = build_model(settings).space.with_ranges(settings.filter_ranges)
dataset, report = apply_filter(read_table(snakemake.input.simulations), space)
log.info("filter report:\n%s", report.to_string(index=False))
write_table(dataset, snakemake.output.dataset)
write_table(report, snakemake.output.report)
plot_filter_report(
    read_table(snakemake.input.status), report, settings.name, snakemake.output.figure
)

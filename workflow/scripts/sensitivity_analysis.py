"""Rule sensitivity_analysis: Sobol' indices from the 0D design, the NN and the PCE."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

from pathlib import Path

from metacirc.io import read_table, write_json, write_latex, write_table
from metacirc.plots.sensitivity import plot_sobol_bars, plot_sobol_heatmaps
from metacirc.stages.sensitivity_analysis import agreement_table, sensitivity_study
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.surrogates.registry import METHODS
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
settings = settings_from_dict(snakemake.params.settings)
model = build_model(settings)
options = snakemake.params.sensitivity
loaded = {Path(f).name: load_largest(f, snakemake.threads) for f in snakemake.input.surrogates}
scalar = {m: s for m, s in loaded.items() if METHODS[m].targets == "scalars"}
signal = next((s for m, s in loaded.items() if METHODS[m].targets == "signal"), None)
result = sensitivity_study(
    model.space, read_table(snakemake.input.design), read_table(snakemake.input.simulations),
    settings.second_order, scalar, signal, options, options["seed"], settings.design_scheme,
)
write_table(result.table, snakemake.output.table)
write_latex(result.table, snakemake.output.latex, float_format="%.3f", longtable=True)
write_table(agreement_table(result.table), snakemake.output.agreement)
log.info("agreement with the reference indices:\n%s", agreement_table(result.table).to_string())
write_json({**result.blocks, "seconds": result.seconds}, snakemake.output.blocks)
plot_sobol_heatmaps(result.table, snakemake.wildcards.entry, snakemake.output.heatmap)
bar_output = options["bar_output"] or model.space.scalar_outputs[0].name
plot_sobol_bars(result.table, bar_output, snakemake.output.bars)
signal_table = result.signal_table if result.signal_table is not None else result.table.iloc[:0]
if result.signal_table is None and model.space.signal_outputs:
    log.info("no signal indices: no 0D design indices and no signal metamodel")
write_table(signal_table, snakemake.output.signal)

"""Rule assess_surrogates: every method's metrics in one table, their timings in another, and
the Q² and error figures (a method capped below every size shown as such)."""

import json
from pathlib import Path

from metacirc.io import read_table, write_table
from metacirc.plots.metamodels import plot_metric_curves
from metacirc.rule_logging import log_to
from metacirc.stages.assess_surrogates import (
    cap_notes,
    caption_with_caps,
    combine_metrics,
    test_set_comparison,
    worst_samples,
    write_metrics_latex,
)
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.surrogates.registry import METHODS

log = log_to(snakemake.log[0])
model_key = snakemake.wildcards.entry
space = build_model(settings_from_dict(snakemake.params.settings)).space
metrics = combine_metrics([read_table(path) for path in snakemake.input.metrics])
test = read_table(snakemake.input.test)
split_info = json.loads(Path(snakemake.input.sizes).read_text())
full_size = split_info["training_sizes"][-1]
design_metrics = combine_metrics([read_table(path) for path in snakemake.input.design_metrics])
write_table(design_metrics, snakemake.output.design_metrics)
# the paper's protocol (held-out design rows) beside the test set the figures rest on
test_sets = {split_info.get("test_set", "design_rows"): (metrics, len(test))}
if split_info.get("test_set") == "independent":
    test_sets["design_rows"] = (design_metrics, split_info["design_test_samples"])
comparison = test_set_comparison(test_sets)
write_table(comparison, snakemake.output.test_sets)
log.info("test sets at the largest size:\n%s", comparison.to_string(index=False))
sweeps = {Path(folder).name: json.loads((Path(folder) / "sweep.json").read_text())
          for folder in snakemake.input.surrogates}  # fmt: skip
caps = {name: max(sweep["fitted_sizes"], default=0) for name, sweep in sweeps.items()
        if sweep["skipped_sizes"]}  # fmt: skip
notes = cap_notes(sweeps)
for note in notes.values():
    log.info("%s", note)
unfitted = {name: notes[name] for name, sweep in sweeps.items() if not sweep["fitted_sizes"]}
labels = {name: method.label or name for name, method in METHODS.items()}
write_table(metrics, snakemake.output.metrics)
write_table(combine_metrics([read_table(path) for path in snakemake.input.timings]),
            snakemake.output.timings)
write_metrics_latex(metrics, snakemake.output.latex,
                    caption_with_caps(f"Metamodels of {model_key} on the "
                                      f"{'independent ' * (len(test_sets) > 1)}test set",
                                      notes))
inputs = [p.name for p in space.sampled_inputs]
write_table(worst_samples(metrics, test, inputs), snakemake.output.worst)
best = metrics[metrics["n_train"] == full_size].groupby("method")["q2"].min()
log.info("lowest Q2 per method at the full size %d:\n%s", full_size, best.to_string())
for figure, metric, title in (
    (snakemake.output.figures[0], "q2", f"{model_key}: 1 − Q² on the test set"),
    (snakemake.output.figures[1], "max_error", f"{model_key}: maximum error on the test set"),
):
    plot_metric_curves(metrics, metric, figure, title, labels, caps, full_size, unfitted)

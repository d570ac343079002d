"""Rule plot_signal_predictions: test signals against their predictions, and the signal error."""

import json
from pathlib import Path

import numpy as np
from metacirc.io import read_table
from metacirc.plots.metamodels import plot_signal_error, plot_signal_examples
from metacirc.rule_logging import log_to
from metacirc.study.entries import model_space, settings_from_dict
from metacirc.surrogates.registry import METHODS

log = log_to(snakemake.log[0])
space = model_space(settings_from_dict(snakemake.params.settings))
signal = space.signal_outputs[0]
# the signal's own grid (its parameter-space file's time:), else its sample index
times = space.signal_times(signal.name)
time_label = "sample" if times is None else f"time ({signal.time.unit})"
times = np.arange(signal.size, dtype=float) if times is None else times
test = read_table(snakemake.input.test)
metrics = read_table(snakemake.input.metrics)
full_size = json.loads(Path(snakemake.input.sizes).read_text())["training_sizes"][-1]
labels = {name: method.label or name for name, method in METHODS.items()}
predictions = {}
for folder in map(Path, snakemake.input.surrogates):
    if METHODS[folder.name].targets != "signal":
        continue
    fitted = json.loads((folder / "sweep.json").read_text())["fitted_sizes"]
    if not fitted:  # capped below every training size: nothing to show
        log.info("%s fitted no training size; left out of the examples", folder.name)
        continue
    table = read_table(folder / str(max(fitted)) / "test_predictions.parquet")
    predictions[folder.name] = table[signal.columns]
# the input whose low and high make the examples (examples_input:), else the first sampled
severity = signal.examples_input or space.sampled_inputs[0].name
order = test[severity].rank(method="first").to_numpy()
healthy = int(abs(order - 0.05 * len(test)).argmin())
diseased = int(abs(order - 0.95 * len(test)).argmin())
cases = {
    f"healthy: {severity} = {test[severity].iloc[healthy]:.2f}": healthy,
    f"diseased: {severity} = {test[severity].iloc[diseased]:.2f}": diseased,
}
log.info("examples: %s; full training size %d", cases, full_size)
plot_signal_examples(times, test[signal.columns], predictions, cases, labels,
                     snakemake.output.examples, signal.unit, signal.name, time_label)
plot_signal_error(metrics, labels, snakemake.output.error)

"""Rule plot_signal_sensitivity: Sobol' indices of each input against time for a signal."""

import numpy as np
from metacirc.io import read_table
from metacirc.plots.sensitivity import plot_signal_indices
from metacirc.rule_logging import log_to
from metacirc.study.entries import model_space, settings_from_dict

log = log_to(snakemake.log[0])
space = model_space(settings_from_dict(snakemake.params.settings))
signal = space.signal_outputs[0]
# the signal's own grid (its parameter-space file's time:), else its sample index
times = space.signal_times(signal.name)
unit = signal.time.unit if signal.time is not None else "sample"
times = np.arange(signal.size, dtype=float) if times is None else times
plot_signal_indices(read_table(snakemake.input.signal), times, snakemake.output.figure,
                    signal=signal.name, time_unit=unit)

"""Rule propose_wave: the design of one wave of an adaptive design, from every run before it."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import json
from pathlib import Path

import pandas as pd
from metacirc.adaptive import AdaptiveSettings, propose_wave
from metacirc.io import read_table, write_json, write_table
from metacirc.splitting import independent_test_rows
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
settings = settings_from_dict(snakemake.params.settings)
space = build_model(settings).space.with_ranges(settings.filter_ranges)
options = snakemake.params.wave
wave = int(snakemake.wildcards.wave)
earlier = [read_table(path) for path in snakemake.input.simulations]
runs = (pd.concat(earlier, ignore_index=True) if earlier
        else pd.DataFrame({"sample_id": pd.Series(dtype="int64")}))
stopped = any(json.loads(Path(path).read_text())["stopped"] for path in snakemake.input.summaries)
test = (independent_test_rows(read_table(snakemake.input.test_dataset), options["train_on"])
        if snakemake.input.test_dataset else None)
design, summary = propose_wave(space, AdaptiveSettings.from_config(options["adaptive"]), wave,
                               runs, stopped, options["seed"], options["train_on"], test)
log.info("wave %d: %d runs after %d; %s", wave, len(design), len(runs), summary)
write_table(design, snakemake.output.design)
write_json(summary, snakemake.output.summary)

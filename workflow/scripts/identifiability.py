"""Rule identifiability: Fisher information of the entry's inverse metamodel at every
synthetic inverse case and profile likelihoods at the first few; the identifiable set."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import numpy as np
import pandas as pd
from metacirc.io import read_table, write_json, write_table
from metacirc.plots.posterior import plot_profiles
from metacirc.stages.identifiability import entry_identifiability
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
configure_tensorflow(snakemake.threads)
params = snakemake.params
surrogate = load_largest(snakemake.input.surrogate, snakemake.threads)
found = entry_identifiability(
    surrogate, read_table(snakemake.input.train), read_table(snakemake.input.test), params.uq,
    params.identifiability, params.solver, params.seed,
)  # fmt: skip
out = snakemake.output
log.info("identifiability of %s (%s):\n%s", snakemake.wildcards.entry, surrogate.method_name,
         found.table.to_string())
write_table(found.table, out.table)
write_table(found.fisher, out.fisher)
profiles = found.profiles
rows = []
names = surrogate.input_names
for p, sample in enumerate(found.profile_cases.get("sample_id", range(len(found.profile_cases)))):
    for k in np.flatnonzero(profiles.profiled):
        for g, value in enumerate(profiles.grid[k]):
            rows.append({"sample_id": sample, "parameter": names[k], "value": value,
                         "delta_chi2": profiles.delta()[p, k, g]})
write_table(pd.DataFrame(rows), out.profiles)
write_json({"method": surrogate.method_name, "cases": len(found.fisher),
            "profile_cases": len(found.profile_cases), "seconds": found.seconds}, out.timing)
plot_profiles(profiles.grid, profiles.delta(), names, surrogate.lower, surrogate.upper,
              out.figure, profiled=profiles.profiled,
              title=f"{snakemake.wildcards.entry}: profile likelihoods at "
                    f"{len(found.profile_cases)} synthetic cases")

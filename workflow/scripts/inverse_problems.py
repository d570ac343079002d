"""Rule inverse_problems: estimate test samples' inputs through the NN (LSTM for a signal),
report the errors as % of range, and re-simulate the estimates on the 0D model."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import numpy as np
from metacirc.io import read_table, write_json, write_latex, write_table
from metacirc.plots.inverse import plot_inverse_history, plot_recovered
from metacirc.stages.inverse_problems import inverse_check, solver_settings
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.study.roles import estimated_inputs
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
configure_tensorflow(snakemake.threads)
model = build_model(settings_from_dict(snakemake.params.settings))
surrogate = load_largest(snakemake.input.surrogate, snakemake.threads)
options = snakemake.params.inverse
entry = options["entry"]  # inverse.entries.<entry>: estimated, fixed and shown inputs
estimated = estimated_inputs(entry, model.space)
test = read_table(snakemake.input.test)
if options["test_cases"] > len(test):
    log.warning("inverse.test_cases is %d but the test set of %s has %d samples: solving %d",
                options["test_cases"], snakemake.wildcards.entry, len(test), len(test))
check = inverse_check(
    model, surrogate, read_table(snakemake.input.train), test, options["test_cases"],
    solver_settings(options), options["seed"], estimated, entry.get("fixed", {}),
)
result = check.result
log.info("%d problems x %d starts: %d iterations in %.1f s (converged: %s)\n%s",
         len(check.estimates), options["starts"], result.iterations_run, result.seconds,
         result.converged, check.errors.to_string())
log.info("0D re-simulation: %d of %d ok; median |misfit|:\n%s",
         int(check.resimulated["ok"].sum()), len(check.resimulated),
         check.resimulated.filter(like="misfit").abs().median().to_string())
write_table(check.errors, snakemake.output.errors)
write_latex(check.errors, snakemake.output.latex, float_format="%.2f",
            caption=f"Inverse problem through the metamodel: error in % of each range "
                    f"({len(check.estimates)} test samples)")
estimates = check.estimates.copy()
# whether each problem's target was reached (a finite misfit below the solver's limit)
estimates.insert(estimates.columns.get_loc("misfit") + 1, "reached", result.reached)
if not result.reached.all():
    log.warning("%d of %d targets not reached (reached = False in estimates.csv)",
                int((~result.reached).sum()), len(result.reached))
write_table(estimates, snakemake.output.estimates)
write_table(check.resimulated, snakemake.output.resimulated)
write_json({"method": surrogate.method_name, "problems": len(check.estimates),
            "starts": options["starts"], "iterations": result.iterations_run,
            "seconds": result.seconds}, snakemake.output.timing)
names = surrogate.input_names
plot_inverse_history(result.history, names, check.reference[0], snakemake.output.history,
                     iterations=result.history_iterations, lower=surrogate.lower,
                     upper=surrogate.upper)
errors = check.errors
shown = entry.get("shown") or errors["parameter"].iloc[int(np.argmin(
    errors["mean_abs_error_percent"].to_numpy()))]
unit = next(p.unit for p in model.space.inputs if p.name == shown)
plot_recovered(check.estimates[f"{shown}_reference"], check.estimates[shown], shown,
               snakemake.output.recovered, unit=unit)

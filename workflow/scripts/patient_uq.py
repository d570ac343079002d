"""Rule patient_uq: inverse UQ of the patient's measurements through the pre-intervention NN,
forward UQ with the shunt through the post-intervention NN and the 0D model, and a subset
of the inverse problems solved on the 0D model itself as a reference."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

import numba
import pandas as pd
from metacirc.analysis.uq import two_sample_distance
from metacirc.io import read_table, write_json, write_latex, write_table
from metacirc.plots.patient_uq import plot_prediction_histograms, plot_running_moments
from metacirc.stages.patient_uq import patient_uq, reference_count, reference_least_squares
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
numba.set_num_threads(min(snakemake.threads, numba.config.NUMBA_NUM_THREADS))  # the 0D runs
configure_tensorflow(snakemake.threads)
uq = snakemake.params.uq
pre_model = build_model(settings_from_dict(snakemake.params.pre))
post_model = build_model(settings_from_dict(snakemake.params.post))
pre_nn = load_largest(snakemake.input.pre_surrogate, snakemake.threads)
post_nn = load_largest(snakemake.input.post_surrogate, snakemake.threads)
pre_train = read_table(snakemake.input.pre_train)
result = patient_uq(pre_model, post_model, pre_nn, post_nn, pre_train, uq,
                    snakemake.params.solver, snakemake.params.seed)
out = snakemake.output
write_table(result.measurements, out.measurements)
write_table(result.estimates, out.estimates)
write_table(result.moments, out.moments)
predictions = pd.concat(
    [result.post_nn.add_prefix("nn_"), result.post_0d.add_prefix("0d_"),
     result.pre_0d.add_prefix("pre_0d_")], axis=1,
)
write_table(predictions, out.predictions)
write_table(result.summary, out.summary)
write_latex(result.summary, out.summary_tex, float_format="%.3g",
            caption="Two-step UQ of the PAH patient: estimated inputs and predicted outputs")
write_table(result.comparison, out.comparison)
log.info("patient change with the shunt:\n%s", result.comparison.to_string())
n_reference = reference_count(uq, len(result.measurements))
measured = list(uq["measurements"])
if n_reference:
    fixed = {**uq["fixed_inputs"]}
    reference = reference_least_squares(
        pre_model, result.measurements.iloc[:n_reference], pre_nn.input_names, pre_nn.lower,
        pre_nn.upper, result.estimated_inputs, fixed,
        pre_train[measured].to_numpy().std(axis=0),
    )
    estimates = reference.estimates
    distance = two_sample_distance(result.estimates[result.estimated_inputs].iloc[:n_reference],
                                   estimates[result.estimated_inputs])
    log.info("0D least squares: %.2f s and %.0f runs per problem, %d problems; distance to "
             "the NN:\n%s", reference.seconds_per_problem, reference.runs_per_problem,
             n_reference, distance.to_string())
    write_table(estimates.assign(seconds_per_problem=reference.seconds_per_problem),
                out.reference)
    timing_reference = {"seconds_per_problem": reference.seconds_per_problem,
                        "problems": n_reference, "runs_per_problem": reference.runs_per_problem,
                        "calls": reference.calls}
    write_table(distance, out.distance)
else:
    write_table(pd.DataFrame(columns=result.estimated_inputs), out.reference)
    write_table(pd.DataFrame(columns=["quantity"]), out.distance)
    timing_reference = None
write_json({"model": snakemake.params.uq["post_model"], "problems": len(result.measurements),
            "starts": snakemake.params.solver["starts"],
            "inverse_seconds": result.seconds["inverse"],
            "forward_nn_seconds": result.seconds["forward_nn"],
            "forward_0d_seconds": result.seconds["forward_0d"],
            "reference": timing_reference}, out.timing)
plot_running_moments(result.moments, out.inputs_figure)
outputs = post_nn.output_names
ok = result.post_0d["status"] == "ok"
plot_prediction_histograms(result.post_nn[outputs], result.post_0d.loc[ok, outputs],
                           out.predictions_figure)

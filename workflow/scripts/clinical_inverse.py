"""Rule clinical_inverse: Model 3's stenosis from the concentration signal with the
clinically measured inputs as measurements (a Gaussian prior term each, or held at the
measured values); the error by severity band beside the all-inputs-free inverse check, the
stenosis profile likelihood by severity band, and from which severity on it identifies
the stenosis."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

from metacirc.io import read_table, write_json, write_table
from metacirc.plots.posterior import plot_profiles
from metacirc.stages.clinical_inverse import clinical_inverse
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads

limit_threads(snakemake.threads)
configure_tensorflow(snakemake.threads)
params = snakemake.params
clinical = params.identifiability["clinical"]
surrogate = load_largest(snakemake.input.surrogate, snakemake.threads)
found = clinical_inverse(
    surrogate, read_table(snakemake.input.train), read_table(snakemake.input.test), params.uq,
    params.identifiability, clinical, params.solver, params.seed,
    free_errors=read_table(snakemake.input.free_estimates),
)  # fmt: skip
out = snakemake.output
treatment = found.bands["treatment"].iloc[0]
log.info("%s error by severity band (measured: %s, treatment %s):\n%s", clinical["target"],
         list(clinical["held"]), treatment, found.bands.to_string())
log.info("profile widths by case:\n%s", found.profile_table.to_string())
threshold = found.severity.threshold
log.info("%s identifiability by severity (identified: 95 %% profile width <= %g %% of range; "
         "threshold: lowest severity from which every band has >= 90 %% identified: %s):\n%s",
         clinical["target"], params.identifiability["identifiable_width"],
         "none" if threshold is None else f"{threshold:g}", found.severity.table.to_string())
write_table(found.bands, out.bands)
write_table(found.estimates, out.estimates)
write_table(found.profile_table, out.profiles)
write_table(found.severity.table, out.severity)
write_json({"method": surrogate.method_name, "cases": len(found.estimates),
            "held": clinical["held"], "treatment": treatment,
            "profiled_cases": len(found.profile_table), "severity_threshold": threshold,
            "seconds": found.seconds}, out.timing)
reference = found.profile_table[f"{clinical['target']}_reference"]
labels = [f"{b}: {v:.2f}" for b, v in zip(found.profile_table["severity_band"], reference,
                                            strict=True)] if len(reference) <= 12 else None
plot_profiles(found.profiles.grid, found.profiles.delta(), surrogate.input_names,
              surrogate.lower, surrogate.upper, out.figure, profiled=found.profiles.profiled,
              title=f"{clinical['target']} profile, {', '.join(clinical['held'])} "
                    f"{'held' if treatment == 'held' else 'measured (prior)'}",
              labels=labels)

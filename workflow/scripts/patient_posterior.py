"""Rule patient_posterior: the PAH patient's Bayesian posterior by emcee through the
pre-intervention metamodel, its ArviZ diagnostics, the posterior predictive of the shunt's
outcomes (post-intervention NN and 0D model) beside the two-step Monte Carlo, and the
Fisher information and profile likelihoods at the MAP estimate."""

from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])  # first: libraries log to it from their import on

from metacirc.analysis.shunt import PANT_2022, outcome_comparison, two_step_outcomes
from metacirc.io import read_table, write_json, write_table
from metacirc.plots.posterior import plot_pairs, plot_predictive, plot_profiles
from metacirc.stages.patient_posterior import patient_posterior
from metacirc.study.entries import build_model, settings_from_dict
from metacirc.surrogates.saved import load_largest
from metacirc.surrogates.tensorflow_setup import configure_tensorflow
from metacirc.surrogates.threads import limit_threads

params = snakemake.params
# The configured thread count, not the job's: Snakemake lowers `threads` to --cores, and an
# emcee chain would carry a last-bit difference of a 1-thread matmul into every draw.
threads = int(params.posterior["threads"])
limit_threads(threads)
configure_tensorflow(threads)
uq = params.uq
pre_nn = load_largest(snakemake.input.pre_surrogate, threads)
emulator = (load_largest(snakemake.input.emulator, threads)
            if snakemake.input.emulator != snakemake.input.pre_surrogate else pre_nn)
post_nn = load_largest(snakemake.input.post_surrogate, threads)
found = patient_posterior(
    pre_nn, emulator, post_nn, build_model(settings_from_dict(params.pre)),
    build_model(settings_from_dict(params.post)), uq, params.posterior, params.identifiability,
    params.solver, params.seed, read_table(snakemake.input.two_step_estimates),
)  # fmt: skip
out = snakemake.output
log.info("posterior diagnostics (emulator %s):\n%s", found.emulator,
         found.diagnostics.to_string())
write_table(found.draws, out.draws)
write_table(found.diagnostics, out.diagnostics)
write_table(found.predictive, out.predictive)
ok = found.predictive["ok"].to_numpy()
posterior_nn = found.predictive.loc[ok].filter(regex="^nn_").rename(columns=lambda c: c[3:])
posterior_0d = found.predictive.loc[ok].filter(regex="^0d_").rename(columns=lambda c: c[3:])
samples = {"posterior predictive (NN)": posterior_nn.reset_index(drop=True),
           "posterior predictive (0D)": posterior_0d.reset_index(drop=True),
           **two_step_outcomes(read_table(snakemake.input.two_step_predictions))}
comparison = outcome_comparison(samples)
comparison["pant_2022_7p6mm_shunt"] = comparison["quantity"].map(PANT_2022)
write_table(comparison, out.comparison)
log.info("posterior predictive beside the two-step Monte Carlo:\n%s", comparison.to_string())
write_table(found.fisher, out.fisher)
write_table(found.identifiability, out.identifiability)
write_json({"emulator": found.emulator, "walkers": params.posterior["walkers"],
            "steps": params.posterior["steps"], "burn_in": params.posterior["burn_in"],
            "draws": len(found.draws), "predictive_draws": len(found.predictive),
            "acceptance_mean": float(found.result.acceptance.mean()),
            "r_hat_max": float(found.diagnostics["r_hat"].max()),
            "ess_bulk_min": float(found.diagnostics["ess_bulk"].min()),
            "seconds": found.seconds}, out.timing)
plot_pairs(found.draws, out.pairs,
           reference=read_table(snakemake.input.two_step_estimates)[list(found.draws.columns)])
plot_predictive(samples, out.predictive_figure, pant=PANT_2022)
plot_profiles(found.profiles.grid, found.profiles.delta(), pre_nn.input_names,
              pre_nn.lower, pre_nn.upper, out.profiles, profiled=found.profiles.profiled,
              title="Profile likelihoods at the patient's MAP estimate")

# Helpers of workflow/rules/emulator_uncertainty.smk: the metamodels with a predictive std, the
# report labels and the final targets (kept apart from the rules, as --lint asks).


def std_methods(model):
    """The entry's swept scalar metamodels with a predictive std
    (metacirc.study.roles.spread_methods)."""
    return roles.spread_methods(SWEPT_METHODS.get(model, []))


def std_surrogates(wildcards):
    return [f"results/{wildcards.entry}/surrogates/{m}" for m in std_methods(wildcards.entry)]


def std_labels(figure):
    """Report labels of an uncertainty result: the entry, the methods shown, the figure."""
    return lambda wildcards: {"model": wildcards.entry, "figure": figure,
                              "method": ", ".join(std_methods(wildcards.entry))}


def ensemble_method(model):
    """The entry's ensemble of the Sobol' spread (metacirc.study.roles.ensemble_method)."""
    return roles.ensemble_method(SWEPT_METHODS.get(model, []))


def ensemble_surrogate(wildcards):
    """The metamodel of the ensemble Sobol' study (the registry's role ``ensemble_sobol``)."""
    return f"results/{wildcards.entry}/surrogates/{ensemble_method(wildcards.entry)}"


def ensemble_labels(figure):
    """Report labels of an ensemble Sobol' result: the entry, the ensemble, the figure."""
    return lambda wildcards: {"model": wildcards.entry, "figure": figure,
                              "method": ensemble_method(wildcards.entry)}


def ensemble_entries():
    """Entries whose ensemble Sobol' study runs: the NN ensemble swept, sensitivity on and
    a Saltelli design (the study checks the ensemble's intervals against its 0D indices)."""
    if not CONFIG["sensitivity"]["enabled"]:
        return []
    return [model for model in MODELS if ensemble_method(model)
            and model_settings(CONFIG, model).is_saltelli]


def emulator_uncertainty_targets():
    targets = []
    for model in MODELS:
        if std_methods(model):
            targets += [f"results/{model}/assessment/coverage.csv",
                        f"results/{model}/assessment/coverage_summary.csv",
                        f"results/{model}/figures/coverage.png",
                        f"results/{model}/figures/coverage.pdf"]
    for model in ensemble_entries():
        targets += [f"results/{model}/sensitivity/ensemble.{ext}" for ext in ("csv", "json", "png")]
    return targets

# Helpers of the posterior, identifiability and clinical-inverse rules (posterior.smk);
# their settings are checked with the rest of the study (metacirc.study.checks).

POSTERIOR = CONFIG["posterior"]
IDENTIFIABILITY = CONFIG["identifiability"]
INVERSE_SOLVER = {k: CONFIG["inverse"][k]
                  for k in ("starts", "iterations", "learning_rate", "tolerance", "patience")}


def posterior_emulator(wildcards):
    """The likelihood's metamodel (metacirc.study.roles.posterior_emulator): the pre
    entry's ensemble where swept and posterior.emulator_variance, else the UQ's NN."""
    entry, method = roles.posterior_emulator(CONFIG)
    return f"results/{entry}/surrogates/{method}"


def posterior_report(name, caption, category, label):
    folder = f"results/{UQ['post_model']}/uq"
    return report(f"{folder}/{name}", caption=f"{CAPTIONS}/{caption}", category=category,
                  subcategory=UQ["post_model"], labels={"model": UQ["post_model"], **label})


def identifiability_entries():
    if not IDENTIFIABILITY["enabled"]:
        return []
    return [m for m in IDENTIFIABILITY["models"] if m in inverse_entries()]


def clinical_entry():
    clinical = IDENTIFIABILITY["clinical"]
    model = clinical["model"]
    if (IDENTIFIABILITY["enabled"] and clinical["enabled"] and model in inverse_entries()
            and model_has_signal(model)):
        return model
    return None


def posterior_targets():
    folder = f"results/{UQ['post_model']}/uq"
    targets = []
    if UQ["enabled"] and POSTERIOR["enabled"]:
        targets += [f"{folder}/posterior_{name}" for name in (
            "diagnostics.csv", "comparison.csv", "identifiability.csv", "pairs.png",
            "predictive.png", "profiles.png")]
    for model in identifiability_entries():
        targets += [f"results/{model}/inverse/identifiability.csv",
                    f"results/{model}/inverse/profiles.png"]
    if clinical_entry():
        targets += [f"results/{clinical_entry()}/inverse/clinical_bands.csv",
                    f"results/{clinical_entry()}/inverse/clinical_profiles.png"]
    return targets

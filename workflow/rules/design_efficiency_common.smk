# Helpers of the runs-against-accuracy rule (design_efficiency.smk), kept apart from the
# rule as --lint asks.

from metacirc.design_efficiency import efficiency_entries


def efficiency_inputs(wildcards):
    """The entry's filtered independent test set, its space file, a user model's build and
    environment, and its own simulations where its design is the Saltelli one."""
    inputs = {
        "test_dataset": f"results/{wildcards.entry}/test_design/dataset.parquet",
        "space": space_file(wildcards),
        "simulator": user_shard_needs(wildcards),
    }
    if model_settings(CONFIG, wildcards.entry).is_saltelli:
        inputs["saltelli_runs"] = f"results/{wildcards.entry}/simulations.parquet"
    return inputs


def efficiency_params(wildcards):
    """Rule params: the comparison's settings, seeds (the master seed and the stage's
    labels), the training pool rule and the study's NN settings."""
    section = CONFIG["efficiency"]
    return {
        "settings": {k: v for k, v in section.items() if k not in ("enabled", "models", "threads")},
        "seed": CONFIG["seed"],
        "labels": ["design_efficiency", wildcards.entry],
        "train_on": CONFIG["filter"]["train_on"],
        "overrides": CONFIG["surrogates"]["settings"].get("nn", {}),
    }


def design_efficiency_targets():
    return [f"results/{entry}/design/efficiency.{ext}"
            for entry in efficiency_entries(CONFIG) for ext in ("csv", "png")]

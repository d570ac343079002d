# Helpers of the adaptive-design rules (simulate_waves.smk), kept apart from the rules as
# --lint asks.


def wave_inputs(kind):
    """Input function: the ``kind`` files (``simulations.parquet``, ``wave.json``) of every
    wave before the job's."""
    return lambda wildcards: [f"results/{wildcards.entry}/waves/{k}/{kind}"
                              for k in range(int(wildcards.wave))]


def adaptive_params(wildcards):
    """Rule params of one wave's proposal: the entry's adaptive settings, filter, seed."""
    settings = model_settings(CONFIG, wildcards.entry)
    return {"adaptive": settings.adaptive, "train_on": CONFIG["filter"]["train_on"],
            "seed": derive_seed(CONFIG["seed"], "adaptive", wildcards.entry, wildcards.wave)}

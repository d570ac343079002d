# Helpers shared by the rules: settled config values and the list of final targets.

import dataclasses

from metacirc.config import enabled_models, model_settings, validate_config

# The schema was checked by `validate` in the Snakefile; this fills nested defaults too.
CONFIG = validate_config(config)
MODELS = enabled_models(CONFIG)
CONDA_ENV = "../../envs/metacirc.yaml"


scattergather:
    simulate=CONFIG["simulation"]["shards"],


wildcard_constraints:
    model="|".join(sorted(set(CONFIG["models"]) | {CONFIG["morris"]["model"]})),


def settings_of(wildcards):
    """The settled settings of the model of a job, as a plain dict (rule params).

    The parameter-space file is the one the job lists as input, so that the model reads
    the same file whose changes make Snakemake rerun the job.
    """
    settings = dataclasses.asdict(model_settings(CONFIG, wildcards.model))
    settings["space_file"] = space_file(wildcards)
    return settings


def space_file(wildcards):
    """The parameter-space file of the model of a job (an input, so edits rerun it)."""
    own = CONFIG["models"].get(wildcards.model, {}).get("space_file")
    return own or f"config/models/{wildcards.model}.yaml"


def dataset_targets(model):
    return [
        f"results/{model}/dataset.parquet",
        f"results/{model}/filter/removed.csv",
        f"results/{model}/filter/removed.png",
        f"results/{model}/split/split.parquet",
    ]


def morris_targets():
    morris = CONFIG["morris"]
    if not morris["enabled"]:
        return []
    return [
        f"results/{morris['model']}/morris/{variant}/ranking.{ext}"
        for variant in morris["variants"]
        for ext in ("csv", "png")
    ]


def all_targets():
    targets = [t for model in MODELS for t in dataset_targets(model)]
    return targets + morris_targets()

# Helpers shared by the rules: settled config values and the list of final targets.

import dataclasses

from metacirc.config import (
    check_models,
    derive_seed,
    enabled_models,
    model_settings,
    space_file_of,
    validate_config,
)

# The schema was checked by `validate` in the Snakefile; this fills nested defaults too,
# and checks variants, option keys and filter ranges against the parameter-space files.
CONFIG = validate_config(config)
check_models(CONFIG)
MODELS = enabled_models(CONFIG)
CONDA_ENV = "../../envs/metacirc.yaml"

# What every job needs to build its model; rules add the fields they use, so that changing
# a filter range, say, reruns the filter and not the simulations.
MODEL_FIELDS = ("name", "variant", "space_file", "options")


scattergather:
    simulate=CONFIG["simulation"]["shards"],


wildcard_constraints:
    model="|".join(sorted(set(CONFIG["models"]) | {CONFIG["morris"]["model"]})),
    scatteritem=r"\d+-of-\d+",


def space_file(wildcards):
    """The parameter-space file of the model of a job (an input, so edits rerun it)."""
    return space_file_of(CONFIG, wildcards.model)


def settings_of(*fields):
    """Rule params: the model's settled settings, only ``MODEL_FIELDS`` and ``fields``.

    The parameter-space file is the one the job lists as input, so that the model reads
    the same file whose changes make Snakemake rerun the job.
    """

    def params(wildcards):
        settings = dataclasses.asdict(model_settings(CONFIG, wildcards.model))
        settings["space_file"] = space_file(wildcards)
        keep = set(MODEL_FIELDS) | set(fields)
        return {key: value for key, value in settings.items() if key in keep}

    return params


def morris_settings(wildcards):
    """Rule params: trajectories, levels and seed of one Morris screening job."""
    morris = CONFIG["morris"]
    seed = morris["seed"]
    if seed is None:
        seed = derive_seed(CONFIG["seed"], "morris", wildcards.model, wildcards.variant)
    return {"trajectories": morris["trajectories"], "levels": morris["levels"], "seed": seed}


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

# Helpers shared by the rules: settled config values and the list of final targets.

import dataclasses
import functools
from pathlib import Path
from types import SimpleNamespace

from metacirc.adaptive import AdaptiveSettings
from metacirc.cluster_resources import ResourceTable, growing, reference_extra_minutes
from metacirc.parameters import load_parameter_space
from metacirc.study import roles
from metacirc.study.checks import check_study
from metacirc.study.entries import (
    enabled_models,
    model_of,
    model_settings,
    space_file_of,
    surrogate_methods,
)
from metacirc.study.roles import estimated_inputs
from metacirc.study.schema import validate_config
from metacirc.study.seeds import derive_seed

# The schema was checked by `validate` in the Snakefile; this fills nested defaults too.
CONFIG = validate_config(config)


scattergather:
    simulate=CONFIG["simulation"]["shards"],


# Every check the schema cannot make (metacirc.study.checks.check_study): variants, option
# keys and filter ranges against the parameter-space files, the methods' settings, the
# application sections, and the shard count in force (`--set-scatter simulate=K` replaces
# simulation.shards); raises on a problem, returns the warnings.
for warning in check_study(CONFIG, len(scatter.simulate("{scatteritem}"))):
    logger.warning(warning)
MODELS = enabled_models(CONFIG)
SWEPT_METHODS = {model: surrogate_methods(CONFIG, model) for model in MODELS}
CONDA_ENV = "../../envs/metacirc.yaml"

#: What each rule file asks `rule all` for, in include order (register_targets).
REGISTERED_TARGETS = []


def register_targets(targets):
    """Register the final targets of one file of rules: a list of paths, or a function of
    no arguments returning one (called once every file is read). Each file registers its
    own, so that adding a stage needs no edit here or in the Snakefile."""
    REGISTERED_TARGETS.append(targets)


def all_targets():
    """Every registered final target (the inputs of `rule all`)."""
    return [t for targets in REGISTERED_TARGETS
            for t in (targets() if callable(targets) else targets)]


def grow(base):
    """A resource that grows with the attempt: base, then 2 x base on the first retry, ...

    A job killed on a cluster for its memory or time limit is retried asking for more."""
    return lambda wildcards, attempt: base * attempt


# Requests of the rules with a benchmark, measured on the default study (see
# metacirc.cluster_resources for the margins and how to regenerate the table).
RESOURCE_TABLE = ResourceTable.load(Path(workflow.basedir) / "workflow" / "resources.yaml")


def measured(rule, resource, study_field=None):
    """``mem_mb`` (MB) or ``runtime`` (minutes) of a job of ``rule``, from the measured
    table, times the attempt. ``study_field`` (``"simulation.mem_mb"``) names a study
    setting that replaces the table's request where the study gives it."""
    section, _, name = (study_field or "").partition(".")
    study_value = (config.get(section) or {}).get(name) if study_field else None
    return growing(RESOURCE_TABLE, rule, resource, study_value)

# What every job needs to build its model; rules add the fields they use, so that changing
# a filter range, say, reruns the filter and not the simulations.
MODEL_FIELDS = ("name", "variant", "space_file", "options", "simulator")


def _any_of(names):
    """A wildcard pattern matching exactly ``names`` (none: a pattern that matches nothing)."""
    return "|".join(sorted(names)) or "(?!)"


ALL_ENTRIES = _any_of(set(CONFIG["models"]) | {CONFIG["morris"]["model"]})
#: Entries whose design is adaptive (workflow/rules/simulate_waves.smk assembles their design and
#: simulations from waves) and the others (sample_design and merge_shards make them).
ADAPTIVE_ENTRIES = _any_of(m for m in MODELS if model_settings(CONFIG, m).is_adaptive)
SAMPLED_ENTRIES = _any_of(
    (set(CONFIG["models"]) | {CONFIG["morris"]["model"]})
    - {m for m in MODELS if model_settings(CONFIG, m).is_adaptive}
)


def adaptive_waves(model):
    """Number of waves of an adaptive entry's design (wave 0 included)."""
    return AdaptiveSettings.from_config(model_settings(CONFIG, model).adaptive).waves


wildcard_constraints:
    wave=r"\d+",
    entry=ALL_ENTRIES,
    # every method swept somewhere: an entry's own `methods` may name one the global list lacks
    method="|".join(sorted({m for swept in SWEPT_METHODS.values() for m in swept})) or "no_method",
    scatteritem=r"\d+-of-\d+",


def space_file(wildcards):
    """The parameter-space file of the model of a job (an input, so edits rerun it)."""
    return space_file_of(CONFIG, wildcards.entry)


def settings_of(*fields):
    """Rule params: the model's settled settings, only ``MODEL_FIELDS`` and ``fields``.

    The parameter-space file is the one the job lists as input, so that the model reads
    the same file whose changes make Snakemake rerun the job.
    """

    def params(wildcards):
        settings = dataclasses.asdict(model_settings(CONFIG, wildcards.entry))
        settings["space_file"] = space_file(wildcards)
        keep = set(MODEL_FIELDS) | set(fields)
        # a built-in model's simulator (None) is left out: its params stay as they were
        return {key: value for key, value in settings.items()
                if key in keep and not (key == "simulator" and value is None)}

    return params


def morris_settings(wildcards):
    """Rule params: trajectories, levels and seed of one Morris screening job."""
    morris = CONFIG["morris"]
    seed = morris["seed"]
    if seed is None:
        seed = derive_seed(CONFIG["seed"], "morris", wildcards.entry, wildcards.variant)
    return {"trajectories": morris["trajectories"], "levels": morris["levels"], "seed": seed}


def has_test_design(model):
    """Whether study entry ``model`` has an independent test set (``test_design``)."""
    return model_settings(CONFIG, model).test_design is not None


def independent_test_set(wildcards):
    """Input of the split: the entry's filtered independent test set, or nothing."""
    if not has_test_design(wildcards.entry):
        return []
    return f"results/{wildcards.entry}/test_design/dataset.parquet"


def dataset_targets():
    """Final targets of the data stages (filter, split; workflow/rules/dataset.smk)."""
    targets = []
    for model in MODELS:
        targets += [
            f"results/{model}/dataset.parquet",
            f"results/{model}/filter/removed.csv",
            f"results/{model}/filter/removed.png",
            f"results/{model}/split/split.parquet",
        ]
        if has_test_design(model):
            targets += [f"results/{model}/test_design/filter/removed.{ext}"
                        for ext in ("csv", "png")]
    return targets


def morris_targets():
    morris = CONFIG["morris"]
    if not morris["enabled"]:
        return []
    return [
        f"results/{morris['model']}/morris/{variant}/ranking.{ext}"
        for variant in morris["variants"]
        for ext in ("csv", "png")
    ]


def surrogate_params(wildcards):
    """Rule params of one sweep job: the method's setting overrides and the master seed."""
    return {
        "overrides": CONFIG["surrogates"]["settings"].get(wildcards.method, {}),
        "seed": CONFIG["seed"],
    }


def method_metrics(wildcards):
    """The metrics table of every method swept on the model of the job."""
    return [
        f"results/{wildcards.entry}/assessment/methods/{method}.csv"
        for method in SWEPT_METHODS[wildcards.entry]
    ]


def assessment_targets():
    """Final targets of the metamodels' assessment (workflow/rules/surrogates.smk)."""
    targets = []
    for model in MODELS:
        if not SWEPT_METHODS[model]:
            continue
        figures = ["q2", "max_error"] + (["rnn_examples", "signal_error"]
                                         if signal_method(model) else [])
        targets += [f"results/{model}/assessment/metrics.{ext}" for ext in ("csv", "tex")]
        targets += [f"results/{model}/figures/{figure}.{ext}" for figure in figures
                    for ext in ("png", "pdf")]
    return targets


UQ = CONFIG["uq"]  # checked by check_study above


def signal_method(model):
    """The signal metamodel of an entry (metacirc.study.roles.signal_method), or None."""
    return roles.signal_method(SWEPT_METHODS.get(model, []))


def sensitivity_surrogates(wildcards):
    """The metamodels of the Sobol' study (metacirc.study.roles.sensitivity_methods)."""
    methods = roles.sensitivity_methods(SWEPT_METHODS.get(wildcards.entry, []))
    return [f"results/{wildcards.entry}/surrogates/{m}" for m in methods]


@functools.cache
def model_has_signal(model):
    """Whether the entry's model has a signal output (its parameter-space file, read once)."""
    return any(o.size > 1 for o in load_parameter_space(space_file_of(CONFIG, model)).outputs)


def sensitivity_params(wildcards):
    sensitivity = CONFIG["sensitivity"]
    return {
        "nn_base_samples": sensitivity["nn_base_samples"],
        "bootstrap_resamples": sensitivity["bootstrap_resamples"],
        "conf_level": sensitivity["conf_level"],
        "bar_output": sensitivity["bar_outputs"].get(wildcards.entry),
        "seed": derive_seed(CONFIG["seed"], "sensitivity", wildcards.entry),
    }


@functools.cache
def inverse_method(model):
    """The metamodel of the inverse check: the first swept differentiable method that
    predicts the model's signal (a model with an output of size > 1) or its scalars
    (metacirc.study.roles.inverse_method, once per entry)."""
    return roles.inverse_method(CONFIG, model)


def uq_surrogate(role):
    """Input function: the metamodel folder the UQ loads for ``uq.<role>`` (nn where swept)."""
    return lambda wildcards: f"results/{UQ[role]}/surrogates/{roles.uq_method(CONFIG, UQ[role])}"


def inverse_options(wildcards):
    """Rule params: the inverse section (less other entries' settings), the entry's own
    estimate/fixed/shown settings and the job's seed."""
    inverse = {k: v for k, v in CONFIG["inverse"].items() if k != "entries"}
    return {**inverse, "entry": CONFIG["inverse"]["entries"].get(wildcards.entry, {}),
            "seed": derive_seed(CONFIG["seed"], "inverse", wildcards.entry)}


def inverse_surrogate(wildcards):
    return f"results/{wildcards.entry}/surrogates/{inverse_method(wildcards.entry)}"


#: Captions, by absolute path: a report() built in a helper function resolves a relative
#: caption against the Snakefile's folder, not this file's.
CAPTIONS = str(Path(workflow.basedir) / "workflow" / "report")


def uq_outputs():
    folder = f"results/{UQ['post_model']}/uq"
    return {
        "measurements": f"{folder}/measurements.csv",
        "estimates": f"{folder}/estimates.csv",
        "moments": f"{folder}/running_moments.csv",
        "predictions": f"{folder}/predictions.parquet",
        "summary": report(f"{folder}/summary.csv", caption=f"{CAPTIONS}/patient_uq_summary.rst",
                          category="Patient UQ", subcategory=UQ["post_model"],
                          labels={"model": UQ["post_model"], "table": "summary"}),
        "summary_tex": f"{folder}/summary.tex",
        "comparison": report(f"{folder}/comparison.csv", caption=f"{CAPTIONS}/patient_uq_comparison.rst",
                             category="Patient UQ", subcategory=UQ["post_model"],
                             labels={"model": UQ["post_model"], "table": "patient change"}),
        "reference": report(f"{folder}/reference_0d.csv", caption=f"{CAPTIONS}/patient_uq_reference.rst",
                            category="Patient UQ", subcategory=UQ["post_model"],
                            labels={"model": UQ["post_model"], "table": "0D reference"}),
        "distance": f"{folder}/reference_distance.csv",
        "timing": f"{folder}/timing.json",
        "inputs_figure": report(f"{folder}/UQ_inputs.png", caption=f"{CAPTIONS}/patient_uq_inputs.rst",
                                category="Patient UQ", subcategory=UQ["post_model"],
                                labels={"model": UQ["post_model"], "figure": "UQ_inputs"}),
        "predictions_figure": report(f"{folder}/UQ_predictions.png",
                                     caption=f"{CAPTIONS}/patient_uq_predictions.rst",
                                     category="Patient UQ", subcategory=UQ["post_model"],
                                     labels={"model": UQ["post_model"], "figure": "UQ_predictions"}),
        "pdfs": [f"{folder}/UQ_inputs.pdf", f"{folder}/UQ_predictions.pdf"],
    }


@functools.cache
def inverse_entries():
    """The entries whose inverse check runs (metacirc.study.roles.inverse_entries)."""
    return roles.inverse_entries(CONFIG)


#: scheduling priorities (Snakemake runs the ready job of highest priority first; it does
#: not see the critical path): the data stages first, since every entry's fits wait for
#: them (at priority 0 the last shards of Models 1 and 3 waited 600 s behind Model 2's
#: fits, and with them Model 3's whole inverse chain); then the jobs an application
#: waits for (see fit_priority); everything else 0
DATA_PRIORITY = 20
APPLICATION_PRIORITY = 10


def fit_priority(wildcards):
    """Priority of a sweep job: the metamodels that an application chain waits for (the
    inverse check's, and with it identifiability and the clinical inverse; the patient
    UQ's and the posterior's) start before the others, so that those chains run beside the
    remaining fits instead of alone at the end of the study (on 2 cores that tail was
    4-5 minutes); every other sweep 0."""
    wanted = {inverse_surrogate(SimpleNamespace(entry=m)) for m in inverse_entries()}
    if UQ["enabled"]:
        wanted |= {uq_surrogate(role)(wildcards) for role in ("pre_model", "post_model")}
        if POSTERIOR["enabled"]:
            wanted.add(posterior_emulator(wildcards))
    path = f"results/{wildcards.entry}/surrogates/{wildcards.method}"
    return APPLICATION_PRIORITY if path in wanted else 0


def cost_entries(wildcards=None):
    """What the cost tables read for each study entry (paths relative to the work dir)."""
    entries = {}
    for model in MODELS:
        space = load_parameter_space(space_file_of(CONFIG, model))
        entries[model] = {
            "model": model_of(CONFIG, model),
            "metrics": bool(SWEPT_METHODS[model]),
            "sensitivity": bool(SWEPT_METHODS[model]) and CONFIG["sensitivity"]["enabled"],
            "inverse": model in inverse_entries(),
            "estimated_inputs": len(estimated_inputs(
                CONFIG["inverse"]["entries"].get(model, {}), space)),
            "scheme": model_settings(CONFIG, model).design_scheme,
        }
    return {"entries": entries, "uq": UQ["enabled"]}


def cost_inputs(wildcards):
    inputs = {}
    for model, entry in cost_entries()["entries"].items():
        inputs[f"{model}_status"] = f"results/{model}/status_counts.csv"
        if has_test_design(model):
            inputs[f"{model}_test_status"] = f"results/{model}/test_design/status_counts.csv"
        if entry["metrics"]:
            inputs[f"{model}_timings"] = f"results/{model}/assessment/timings.csv"
        if entry["sensitivity"]:
            inputs[f"{model}_sensitivity"] = f"results/{model}/sensitivity/blocks.json"
        if entry["inverse"]:
            inputs[f"{model}_inverse"] = f"results/{model}/inverse/timing.json"
    if UQ["enabled"]:
        inputs["uq"] = uq_outputs()["timing"]
    return inputs


def sensitivity_targets():
    """Final targets of the Sobol' study (workflow/rules/sensitivity_analysis.smk)."""
    targets = []
    if CONFIG["sensitivity"]["enabled"]:
        for model in MODELS:
            if SWEPT_METHODS[model]:
                targets += [f"results/{model}/sensitivity/sobol.csv"]
                if model_has_signal(model):
                    targets += [f"results/{model}/sensitivity/signal_indices.png"]
    return targets


def inverse_targets():
    """Final targets of the inverse checks (workflow/rules/inverse_problems.smk)."""
    if not CONFIG["inverse"]["enabled"]:
        return []
    return [f"results/{model}/inverse/errors.csv" for model in inverse_entries()]


def patient_uq_targets():
    """Final targets of the patient's two-step UQ (workflow/rules/patient_uq.smk)."""
    if not UQ["enabled"]:
        return []
    return [t for value in uq_outputs().values()
            for t in (value if isinstance(value, list) else [value])]

# Helpers of the history-matching rules (history_matching.smk), kept apart from the
# rules as --lint asks. The section's target (metacirc.study.entries.matching_target): the PAH patient of the uq section by default, or the study entry
# `history_matching.entry` with its own measurements.

from metacirc.study.entries import matching_target
from metacirc.study.schema import user_entries

HISTORY_MATCHING = CONFIG["history_matching"]  # checked by check_applications
HM_TARGET = matching_target(CONFIG)
HM_FOLDER = HM_TARGET.folder
#: The uq section the patient's stage reads: its own, or with the history_matching
#: section's measurements and fixed inputs where that names them.
HM_PATIENT_UQ = UQ if (HM_TARGET.measurements_field, HM_TARGET.fixed_field) == (
    "uq.measurements", "uq.fixed_inputs") else {
    **UQ, "measurements": HM_TARGET.measurements, "fixed_inputs": HM_TARGET.fixed_inputs}
#: The report's subcategory and label: the post-intervention entry for the patient (as
#: before the section could name a target), else the matched entry.
HM_SHOWN = UQ["post_model"] if HM_TARGET.patient else HM_TARGET.entry


def hm_report(name, caption, label):
    return report(f"{HM_FOLDER}/{name}", caption=f"{CAPTIONS}/{caption}",
                  category="History matching", subcategory=HM_SHOWN,
                  labels={"model": HM_SHOWN, **label})


def hm_inputs(wildcards):
    """The target entry's parameter-space file, its build and environment markers (a user
    model's), and for the patient the post-intervention entry's space file."""
    needs = {"pre_space": space_file_of(CONFIG, HM_TARGET.entry),
             "simulator": user_shard_needs(SimpleNamespace(entry=HM_TARGET.entry))}
    if HM_TARGET.patient:
        needs["post_space"] = space_file_of(CONFIG, UQ["post_model"])
    return needs


def hm_threads(wildcards):
    """One thread for a built-in model (the GP solves and the sampler give the same numbers
    whatever --cores); a user model's simulator.threads (else simulation.threads), on which
    its samples run side by side."""
    if HM_TARGET.entry in user_entries(CONFIG):
        return user_shard_threads(SimpleNamespace(entry=HM_TARGET.entry))
    return 1


def design_runs_of(model):
    """0D runs of an entry's design (an adaptive one's budget)."""
    space = load_parameter_space(space_file_of(CONFIG, model))
    return model_settings(CONFIG, model).runs(len(space.sampled_inputs))


def history_matching_targets():
    if not HM_TARGET.runs:
        return []
    names = ["waves.csv", "runs.parquet", "posterior_diagnostics.csv", "predictive.csv",
             "nroy_pairs.png", "outputs_by_wave.png"]
    if HM_TARGET.patient:
        names.insert(4, "comparison.csv")
    else:
        names.insert(4, "predictive_summary.csv")
    return [f"{HM_FOLDER}/{name}" for name in names]

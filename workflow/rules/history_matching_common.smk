# Helpers of the history-matching rules (history_matching.smk), kept apart from the
# rules as --lint asks.

HISTORY_MATCHING = CONFIG["history_matching"]  # checked by check_applications
HM_FOLDER = f"results/{UQ['post_model']}/history_matching"


def hm_report(name, caption, label):
    return report(f"{HM_FOLDER}/{name}", caption=f"{CAPTIONS}/{caption}",
                  category="History matching", subcategory=UQ["post_model"],
                  labels={"model": UQ["post_model"], **label})


def design_runs_of(model):
    """0D runs of an entry's design (an adaptive one's budget)."""
    space = load_parameter_space(space_file_of(CONFIG, model))
    return model_settings(CONFIG, model).runs(len(space.sampled_inputs))


def history_matching_targets():
    if not (UQ["enabled"] and HISTORY_MATCHING["enabled"]):
        return []
    return [f"{HM_FOLDER}/{name}" for name in (
        "waves.csv", "runs.parquet", "posterior_diagnostics.csv", "predictive.csv",
        "comparison.csv", "nroy_pairs.png", "outputs_by_wave.png")]

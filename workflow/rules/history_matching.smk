# History matching (workflow/metacirc/stages/history_matching.py): waves of 0D runs of
# the section's target entry inside the space its measurements have not ruled out yet, the
# posterior on the last wave's emulator and its predictive on the 0D model. For the PAH
# patient (the default target) the predictive is the shunt's, then set beside the
# full-design posterior's; for another entry, a user model's included, it is the matched
# outputs' (results/<entry>/history_matching/).


register_targets(history_matching_targets)  # history_matching_common.smk

localrules:
    compare_history_matching,


rule history_matching:
    input:
        # the target's space file, a user model's build and environment, the patient's
        # post-intervention space file
        unpack(hm_inputs),
    output:
        waves=hm_report("waves.csv", "history_matching_waves.rst", {"table": "waves"}),
        runs=f"{HM_FOLDER}/runs.parquet",
        nroy=f"{HM_FOLDER}/nroy.parquet",
        measurements=f"{HM_FOLDER}/measurements.csv",
        draws=f"{HM_FOLDER}/posterior_draws.csv",
        diagnostics=hm_report("posterior_diagnostics.csv", "history_matching_posterior.rst",
                              {"table": "posterior R-hat and ESS"}),
        predictive=f"{HM_FOLDER}/predictive.csv",
        summary=(f"{HM_FOLDER}/predictive_summary.csv" if HM_TARGET.patient else
                 hm_report("predictive_summary.csv", "history_matching_predictive.rst",
                           {"table": "posterior predictive of the measured outputs"})),
        timing=f"{HM_FOLDER}/timing.json",
        pairs=hm_report("nroy_pairs.png", "history_matching_waves.rst",
                        {"figure": "NROY by wave"}),
        outputs=hm_report("outputs_by_wave.png", "history_matching_waves.rst",
                          {"figure": "outputs by wave"}),
        pdfs=[f"{HM_FOLDER}/nroy_pairs.pdf", f"{HM_FOLDER}/outputs_by_wave.pdf"],
    params:
        # the patient's params are those of before the section could name a target (a
        # study that ran reruns nothing); another entry's carry `target` instead
        **(dict(
            pre=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["pre_model"])),
            post=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["post_model"])),
            uq=HM_PATIENT_UQ,
        ) if HM_TARGET.patient else dict(
            pre=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, HM_TARGET.entry)),
            target=HM_TARGET.as_dict(),
        )),
        section=HISTORY_MATCHING,
        posterior=POSTERIOR,
        seed=derive_seed(CONFIG["seed"], "history_matching"),
    log:
        f"logs/history_matching/{HM_TARGET.label}.log",
    benchmark:
        f"benchmarks/rules/history_matching/{HM_TARGET.label}.tsv"
    # one thread for a built-in model: the GP solves and the sampler give the same numbers
    # whatever --cores; a user model's simulator.threads
    threads: hm_threads
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=grow(3000),
        runtime=grow(30),
    conda:
        CONDA_ENV
    script:
        "../scripts/history_matching.py"


rule compare_history_matching:
    input:
        summary=f"{HM_FOLDER}/predictive_summary.csv",
        runs=f"{HM_FOLDER}/runs.parquet",
        # the full-design posterior, where the study runs it
        full_design=lambda wildcards: (
            [f"results/{UQ['post_model']}/uq/posterior_comparison.csv"]
            if POSTERIOR["enabled"] else []
        ),
    output:
        comparison=hm_report("comparison.csv", "compare_history_matching.rst",
                             {"table": "beside the full-design posterior"}),
    params:
        design_runs=lambda wildcards: design_runs_of(UQ["pre_model"]),
    log:
        "logs/compare_history_matching/patient.log",
    threads: 1
    resources:
        mem_mb=grow(1000),
        runtime=grow(10),
    conda:
        CONDA_ENV
    script:
        "../scripts/compare_history_matching.py"

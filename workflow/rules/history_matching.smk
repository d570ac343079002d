# History matching of the PAH patient (workflow/metacirc/stages/history_matching.py):
# waves of 0D runs of the pre-intervention entry inside the space the measurements have not
# ruled out yet, the posterior on the last wave's emulator and its predictive of the shunt
# on the 0D model; then the same predictive beside the full-design posterior's.


register_targets(history_matching_targets)  # history_matching_common.smk

localrules:
    compare_history_matching,


rule history_matching:
    input:
        pre_space=space_file_of(CONFIG, UQ["pre_model"]),
        post_space=space_file_of(CONFIG, UQ["post_model"]),
    output:
        waves=hm_report("waves.csv", "history_matching_waves.rst", {"table": "waves"}),
        runs=f"{HM_FOLDER}/runs.parquet",
        nroy=f"{HM_FOLDER}/nroy.parquet",
        measurements=f"{HM_FOLDER}/measurements.csv",
        draws=f"{HM_FOLDER}/posterior_draws.csv",
        diagnostics=hm_report("posterior_diagnostics.csv", "history_matching_posterior.rst",
                              {"table": "posterior R-hat and ESS"}),
        predictive=f"{HM_FOLDER}/predictive.csv",
        summary=f"{HM_FOLDER}/predictive_summary.csv",
        timing=f"{HM_FOLDER}/timing.json",
        pairs=hm_report("nroy_pairs.png", "history_matching_waves.rst",
                        {"figure": "NROY by wave"}),
        outputs=hm_report("outputs_by_wave.png", "history_matching_waves.rst",
                          {"figure": "outputs by wave"}),
        pdfs=[f"{HM_FOLDER}/nroy_pairs.pdf", f"{HM_FOLDER}/outputs_by_wave.pdf"],
    params:
        pre=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["pre_model"])),
        post=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["post_model"])),
        uq=UQ,
        section=HISTORY_MATCHING,
        posterior=POSTERIOR,
        seed=derive_seed(CONFIG["seed"], "history_matching"),
    log:
        "logs/history_matching/patient.log",
    benchmark:
        "benchmarks/rules/history_matching/patient.tsv"
    # one thread: the GP solves and the sampler give the same numbers whatever --cores
    threads: 1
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

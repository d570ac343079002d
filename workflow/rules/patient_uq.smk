# The PAH patient's two-step UQ: inverse problems through the pre-intervention
# metamodel, then the shunt's outcome through the post-intervention one and the 0D model.

register_targets(patient_uq_targets)  # workflow/rules/common.smk


rule patient_uq:
    input:
        pre_surrogate=uq_surrogate("pre_model"),
        post_surrogate=uq_surrogate("post_model"),
        pre_train=f"results/{UQ['pre_model']}/split/train.parquet",
        pre_space=space_file_of(CONFIG, UQ["pre_model"]),
        post_space=space_file_of(CONFIG, UQ["post_model"]),
    output:
        **uq_outputs(),
    params:
        pre=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["pre_model"])),
        post=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["post_model"])),
        uq=UQ,
        solver={k: CONFIG["inverse"][k] for k in ("starts", "iterations", "learning_rate", "tolerance", "patience")},
        seed=derive_seed(CONFIG["seed"], "uq"),
    log:
        "logs/patient_uq/uq.log",
    benchmark:
        "benchmarks/rules/patient_uq/uq.tsv"
    threads: UQ["threads"]
    # the posterior waits for this job; started as soon as its networks exist, the two run
    # beside the other fits instead of alone at the end of the study
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("patient_uq", "mem_mb"),
        # the measured request covers the default study's 64 0D reference problems; more
        # (reference_problems: all solves every sample's) ask for their time on top
        runtime=lambda wildcards, attempt: (
            measured("patient_uq", "runtime")(wildcards, attempt)
            + reference_extra_minutes(UQ["reference_problems"], UQ["samples"]) * attempt
        ),
    conda:
        CONDA_ENV
    script:
        "../scripts/patient_uq.py"

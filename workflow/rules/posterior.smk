# Bayesian posterior of the PAH patient (emcee, ArviZ), identifiability (Fisher
# information, profile likelihoods) of the inverse entries, and Model 3's clinical inverse.


register_targets(posterior_targets)  # posterior_common.smk


rule patient_posterior:
    input:
        pre_surrogate=uq_surrogate("pre_model"),
        emulator=posterior_emulator,
        post_surrogate=uq_surrogate("post_model"),
        pre_space=space_file_of(CONFIG, UQ["pre_model"]),
        post_space=space_file_of(CONFIG, UQ["post_model"]),
        two_step_predictions=f"results/{UQ['post_model']}/uq/predictions.parquet",
        two_step_estimates=f"results/{UQ['post_model']}/uq/estimates.csv",
    output:
        draws=f"results/{UQ['post_model']}/uq/posterior_draws.csv",
        diagnostics=posterior_report("posterior_diagnostics.csv", "patient_posterior_diagnostics.rst",
                                     "Patient UQ", {"table": "posterior R-hat and ESS"}),
        predictive=f"results/{UQ['post_model']}/uq/posterior_predictive.csv",
        comparison=posterior_report("posterior_comparison.csv", "patient_posterior_comparison.rst",
                                    "Patient UQ", {"table": "posterior vs two-step MC"}),
        fisher=f"results/{UQ['post_model']}/uq/posterior_fisher.csv",
        identifiability=posterior_report("posterior_identifiability.csv",
                                         "patient_posterior_identifiability.rst", "Identifiability",
                                         {"table": "patient (MAP)"}),
        timing=f"results/{UQ['post_model']}/uq/posterior_timing.json",
        pairs=posterior_report("posterior_pairs.png", "patient_posterior_pairs.rst", "Patient UQ",
                               {"figure": "posterior pair plot"}),
        predictive_figure=posterior_report("posterior_predictive.png",
                                           "patient_posterior_predictive.rst", "Patient UQ",
                                           {"figure": "posterior predictive vs two-step MC"}),
        profiles=posterior_report("posterior_profiles.png", "patient_posterior_identifiability.rst",
                                  "Identifiability", {"figure": "patient profiles (MAP)"}),
        pdfs=[f"results/{UQ['post_model']}/uq/posterior_{name}.pdf"
              for name in ("pairs", "predictive", "profiles")],
    params:
        pre=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["pre_model"])),
        post=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["post_model"])),
        uq=UQ,
        posterior=POSTERIOR,
        identifiability=IDENTIFIABILITY,
        solver=INVERSE_SOLVER,
        seed=derive_seed(CONFIG["seed"], "posterior"),
    log:
        "logs/patient_posterior/posterior.log",
    benchmark:
        "benchmarks/rules/patient_posterior/posterior.tsv"
    threads: POSTERIOR["threads"]
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("patient_posterior", "mem_mb"),
        runtime=measured("patient_posterior", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/patient_posterior.py"


rule identifiability:
    input:
        train="results/{entry}/split/train.parquet",
        test="results/{entry}/split/test.parquet",
        space=space_file,
        surrogate=inverse_surrogate,
    output:
        table=report(
            "results/{entry}/inverse/identifiability.csv",
            caption="../report/identifiability.rst",
            category="Identifiability",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "identifiable inputs"},
        ),
        fisher="results/{entry}/inverse/fisher.csv",
        profiles="results/{entry}/inverse/profiles.csv",
        timing="results/{entry}/inverse/identifiability_timing.json",
        figure=report(
            "results/{entry}/inverse/profiles.png",
            caption="../report/identifiability_profiles.rst",
            category="Identifiability",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "profile likelihoods"},
        ),
        pdf="results/{entry}/inverse/profiles.pdf",
    params:
        uq=UQ,
        identifiability=IDENTIFIABILITY,
        solver=INVERSE_SOLVER,
        seed=lambda wildcards: derive_seed(CONFIG["seed"], "identifiability", wildcards.entry),
    log:
        "logs/identifiability/{entry}.log",
    benchmark:
        "benchmarks/rules/identifiability/{entry}.tsv"
    threads: CONFIG["surrogates"]["threads"]
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("identifiability", "mem_mb"),
        runtime=measured("identifiability", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/identifiability.py"


rule clinical_inverse:
    input:
        train="results/{entry}/split/train.parquet",
        test="results/{entry}/split/test.parquet",
        space=space_file,
        surrogate=inverse_surrogate,
        free_estimates="results/{entry}/inverse/estimates.csv",
    output:
        bands=report(
            "results/{entry}/inverse/clinical_bands.csv",
            caption="../report/clinical_inverse_bands.rst",
            category="Identifiability",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "clinical inverse: error by severity"},
        ),
        estimates="results/{entry}/inverse/clinical_estimates.csv",
        profiles="results/{entry}/inverse/clinical_profiles.csv",
        severity=report(
            "results/{entry}/inverse/stenosis_identifiability.csv",
            caption="../report/clinical_inverse_stenosis.rst",
            category="Identifiability",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "stenosis identifiability by severity"},
        ),
        timing="results/{entry}/inverse/clinical_timing.json",
        figure=report(
            "results/{entry}/inverse/clinical_profiles.png",
            caption="../report/clinical_inverse_profiles.rst",
            category="Identifiability",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "clinical stenosis profiles"},
        ),
        pdf="results/{entry}/inverse/clinical_profiles.pdf",
    params:
        uq=UQ,
        identifiability=IDENTIFIABILITY,
        solver=INVERSE_SOLVER,
        seed=lambda wildcards: derive_seed(CONFIG["seed"], "clinical_inverse", wildcards.entry),
    log:
        "logs/clinical_inverse/{entry}.log",
    benchmark:
        "benchmarks/rules/clinical_inverse/{entry}.tsv"
    threads: CONFIG["surrogates"]["threads"]
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("clinical_inverse", "mem_mb"),
        runtime=measured("clinical_inverse", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/clinical_inverse.py"

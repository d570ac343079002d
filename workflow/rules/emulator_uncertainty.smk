# Emulator uncertainty: coverage of the predictive intervals (NN ensemble, GP) on the test
# set before and after calibration, and Sobol' indices with the NN ensemble's spread.


register_targets(emulator_uncertainty_targets)  # emulator_uncertainty_common.smk


rule assess_coverage:
    input:
        train="results/{entry}/split/train.parquet",
        test="results/{entry}/split/test.parquet",
        surrogates=std_surrogates,
    output:
        table=report(
            "results/{entry}/assessment/coverage.csv",
            caption=f"{CAPTIONS}/assess_coverage.rst",
            category="Emulator uncertainty",
            subcategory="{entry}",
            labels=std_labels("coverage (CSV)"),
        ),
        summary="results/{entry}/assessment/coverage_summary.csv",
        figure=report(
            "results/{entry}/figures/coverage.png",
            caption=f"{CAPTIONS}/assess_coverage.rst",
            category="Emulator uncertainty",
            subcategory="{entry}",
            labels=std_labels("reliability diagram"),
        ),
        pdf="results/{entry}/figures/coverage.pdf",
    log:
        "logs/assess_coverage/{entry}.log",
    benchmark:
        "benchmarks/rules/assess_coverage/{entry}.tsv"
    threads: 1
    resources:
        mem_mb=measured("assess_coverage", "mem_mb"),
        runtime=measured("assess_coverage", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/assess_coverage.py"


rule ensemble_sensitivity:
    input:
        sobol="results/{entry}/sensitivity/sobol.csv",
        blocks="results/{entry}/sensitivity/blocks.json",
        ensemble=ensemble_surrogate,
        space=space_file,
    output:
        table=report(
            "results/{entry}/sensitivity/ensemble.csv",
            caption=f"{CAPTIONS}/ensemble_sensitivity.rst",
            category="Emulator uncertainty",
            subcategory="{entry}",
            labels=ensemble_labels("ensemble Sobol' (CSV)"),
        ),
        summary="results/{entry}/sensitivity/ensemble.json",
        figure=report(
            "results/{entry}/sensitivity/ensemble.png",
            caption=f"{CAPTIONS}/ensemble_sensitivity.rst",
            category="Emulator uncertainty",
            subcategory="{entry}",
            labels=ensemble_labels("ensemble Sobol' vs 0D"),
        ),
        pdf="results/{entry}/sensitivity/ensemble.pdf",
    params:
        settings=settings_of(),
        sensitivity=sensitivity_params,
    log:
        "logs/ensemble_sensitivity/{entry}.log",
    benchmark:
        "benchmarks/rules/ensemble_sensitivity/{entry}.tsv"
    threads: 1
    resources:
        mem_mb=measured("ensemble_sensitivity", "mem_mb"),
        runtime=measured("ensemble_sensitivity", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/ensemble_sensitivity.py"

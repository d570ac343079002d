register_targets(assessment_targets)  # workflow/rules/common.smk


rule fit_surrogates:
    input:
        train="results/{entry}/split/train.parquet",
        test="results/{entry}/split/test.parquet",
        design_test="results/{entry}/split/design_test.parquet",
        sizes="results/{entry}/split/training_sizes.json",
        space=space_file,
    output:
        surrogates=directory("results/{entry}/surrogates/{method}"),
        metrics="results/{entry}/assessment/methods/{method}.csv",
        design_metrics="results/{entry}/assessment/methods/{method}.design_rows.csv",
        timings="results/{entry}/assessment/timings/{method}.csv",
    params:
        settings=settings_of(),
        sweep=surrogate_params,
    log:
        "logs/fit_surrogates/{entry}/{method}.log",
    benchmark:
        "benchmarks/rules/fit_surrogates/{entry}/{method}.tsv"
    threads: CONFIG["surrogates"]["threads"]
    priority: fit_priority
    resources:
        mem_mb=measured("fit_surrogates", "mem_mb", "surrogates.mem_mb"),
        runtime=measured("fit_surrogates", "runtime", "surrogates.runtime_min"),
    conda:
        CONDA_ENV
    script:
        "../scripts/fit_surrogates.py"


rule assess_surrogates:
    input:
        metrics=method_metrics,
        design_metrics=lambda wildcards: [
            f"results/{wildcards.entry}/assessment/methods/{method}.design_rows.csv"
            for method in SWEPT_METHODS[wildcards.entry]
        ],
        timings=lambda wildcards: [
            f"results/{wildcards.entry}/assessment/timings/{method}.csv"
            for method in SWEPT_METHODS[wildcards.entry]
        ],
        test="results/{entry}/split/test.parquet",
        sizes="results/{entry}/split/training_sizes.json",
        space=space_file,
        surrogates=lambda wildcards: [
            f"results/{wildcards.entry}/surrogates/{method}" for method in SWEPT_METHODS[wildcards.entry]
        ],
    output:
        metrics=report(
            "results/{entry}/assessment/metrics.csv",
            caption="../report/assess_surrogates_metrics.rst",
            category="Metamodels",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "metrics (CSV)"},
        ),
        latex="results/{entry}/assessment/metrics.tex",
        design_metrics="results/{entry}/assessment/metrics_design_rows.csv",
        test_sets=report(
            "results/{entry}/assessment/test_sets.csv",
            caption="../report/assess_surrogates_test_sets.rst",
            category="Metamodels",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "independent vs held-out test set"},
        ),
        timings="results/{entry}/assessment/timings.csv",
        worst="results/{entry}/assessment/worst_samples.csv",
        figures=[
            report(
                f"results/{{entry}}/figures/{figure}.png",
                caption=f"../report/assess_surrogates_{figure}.rst",
                category="Metamodels",
                subcategory="{entry}",
                labels={"model": "{entry}", "figure": figure},
            )
            for figure in ("q2", "max_error")
        ],
        pdfs=["results/{entry}/figures/q2.pdf", "results/{entry}/figures/max_error.pdf"],
    params:
        settings=settings_of(),
    log:
        "logs/assess_surrogates/{entry}.log",
    benchmark:
        "benchmarks/rules/assess_surrogates/{entry}.tsv"
    threads: 1
    resources:
        mem_mb=measured("assess_surrogates", "mem_mb"),
        runtime=measured("assess_surrogates", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/assess_surrogates.py"


rule plot_signal_predictions:
    input:
        metrics="results/{entry}/assessment/metrics.csv",
        test="results/{entry}/split/test.parquet",
        sizes="results/{entry}/split/training_sizes.json",
        space=space_file,
        surrogates=lambda wildcards: [
            f"results/{wildcards.entry}/surrogates/{method}" for method in SWEPT_METHODS[wildcards.entry]
        ],
    output:
        examples=report(
            "results/{entry}/figures/rnn_examples.png",
            caption="../report/plot_signal_predictions_examples.rst",
            category="Metamodels",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "rnn_examples"},
        ),
        examples_pdf="results/{entry}/figures/rnn_examples.pdf",
        error=report(
            "results/{entry}/figures/signal_error.png",
            caption="../report/plot_signal_predictions_error.rst",
            category="Metamodels",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "signal_error"},
        ),
        error_pdf="results/{entry}/figures/signal_error.pdf",
    params:
        settings=settings_of(),
        methods=lambda wildcards: SWEPT_METHODS[wildcards.entry],
    log:
        "logs/plot_signal_predictions/{entry}.log",
    benchmark:
        "benchmarks/rules/plot_signal_predictions/{entry}.tsv"
    threads: 1
    resources:
        mem_mb=measured("plot_signal_predictions", "mem_mb"),
        runtime=measured("plot_signal_predictions", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/plot_signal_predictions.py"

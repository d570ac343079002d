register_targets(assessment_targets)  # workflow/rules/common.smk


rule fit_surrogates:
    input:
        train="results/{model}/split/train.parquet",
        test="results/{model}/split/test.parquet",
        design_test="results/{model}/split/design_test.parquet",
        sizes="results/{model}/split/training_sizes.json",
        space=space_file,
    output:
        surrogates=directory("results/{model}/surrogates/{method}"),
        metrics="results/{model}/assessment/methods/{method}.csv",
        design_metrics="results/{model}/assessment/methods/{method}.design_rows.csv",
        timings="results/{model}/assessment/timings/{method}.csv",
    params:
        settings=settings_of(),
        sweep=surrogate_params,
    log:
        "logs/fit_surrogates/{model}/{method}.log",
    benchmark:
        "benchmarks/rules/fit_surrogates/{model}/{method}.tsv"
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
            f"results/{wildcards.model}/assessment/methods/{method}.design_rows.csv"
            for method in SWEPT_METHODS[wildcards.model]
        ],
        timings=lambda wildcards: [
            f"results/{wildcards.model}/assessment/timings/{method}.csv"
            for method in SWEPT_METHODS[wildcards.model]
        ],
        test="results/{model}/split/test.parquet",
        sizes="results/{model}/split/training_sizes.json",
        space=space_file,
        surrogates=lambda wildcards: [
            f"results/{wildcards.model}/surrogates/{method}" for method in SWEPT_METHODS[wildcards.model]
        ],
    output:
        metrics=report(
            "results/{model}/assessment/metrics.csv",
            caption="../report/assess_surrogates_metrics.rst",
            category="Metamodels",
            subcategory="{model}",
            labels={"model": "{model}", "table": "metrics (CSV)"},
        ),
        latex="results/{model}/assessment/metrics.tex",
        design_metrics="results/{model}/assessment/metrics_design_rows.csv",
        test_sets=report(
            "results/{model}/assessment/test_sets.csv",
            caption="../report/assess_surrogates_test_sets.rst",
            category="Metamodels",
            subcategory="{model}",
            labels={"model": "{model}", "table": "independent vs held-out test set"},
        ),
        timings="results/{model}/assessment/timings.csv",
        worst="results/{model}/assessment/worst_samples.csv",
        figures=[
            report(
                f"results/{{model}}/figures/{figure}.png",
                caption=f"../report/assess_surrogates_{figure}.rst",
                category="Metamodels",
                subcategory="{model}",
                labels={"model": "{model}", "figure": figure},
            )
            for figure in ("q2", "max_error")
        ],
        pdfs=["results/{model}/figures/q2.pdf", "results/{model}/figures/max_error.pdf"],
    params:
        settings=settings_of(),
    log:
        "logs/assess_surrogates/{model}.log",
    benchmark:
        "benchmarks/rules/assess_surrogates/{model}.tsv"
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
        metrics="results/{model}/assessment/metrics.csv",
        test="results/{model}/split/test.parquet",
        sizes="results/{model}/split/training_sizes.json",
        space=space_file,
        surrogates=lambda wildcards: [
            f"results/{wildcards.model}/surrogates/{method}" for method in SWEPT_METHODS[wildcards.model]
        ],
    output:
        examples=report(
            "results/{model}/figures/rnn_examples.png",
            caption="../report/plot_signal_predictions_examples.rst",
            category="Metamodels",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "rnn_examples"},
        ),
        examples_pdf="results/{model}/figures/rnn_examples.pdf",
        error=report(
            "results/{model}/figures/signal_error.png",
            caption="../report/plot_signal_predictions_error.rst",
            category="Metamodels",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "signal_error"},
        ),
        error_pdf="results/{model}/figures/signal_error.pdf",
    params:
        settings=settings_of(),
        methods=lambda wildcards: SWEPT_METHODS[wildcards.model],
    log:
        "logs/plot_signal_predictions/{model}.log",
    benchmark:
        "benchmarks/rules/plot_signal_predictions/{model}.tsv"
    threads: 1
    resources:
        mem_mb=measured("plot_signal_predictions", "mem_mb"),
        runtime=measured("plot_signal_predictions", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/plot_signal_predictions.py"

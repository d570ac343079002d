register_targets(dataset_targets)  # workflow/rules/common.smk


rule filter_physiological:
    input:
        simulations="results/{model}/simulations.parquet",
        status="results/{model}/status_counts.csv",
        space=space_file,
    output:
        dataset="results/{model}/dataset.parquet",
        report=report(
            "results/{model}/filter/removed.csv",
            caption="../report/filter_physiological.rst",
            category="Datasets",
            subcategory="{model}",
        ),
        figure=report(
            "results/{model}/filter/removed.png",
            caption="../report/filter_physiological.rst",
            category="Datasets",
            subcategory="{model}",
        ),
    params:
        settings=settings_of("filter_ranges"),
    log:
        "logs/filter_physiological/{model}.log",
    benchmark:
        "benchmarks/rules/filter_physiological/{model}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("filter_physiological", "mem_mb"),
        runtime=measured("filter_physiological", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/filter_physiological.py"


use rule filter_physiological as filter_test_design with:
    input:
        simulations="results/{model}/test_design/simulations.parquet",
        status="results/{model}/test_design/status_counts.csv",
        space=space_file,
    output:
        dataset="results/{model}/test_design/dataset.parquet",
        report="results/{model}/test_design/filter/removed.csv",
        figure="results/{model}/test_design/filter/removed.png",
    log:
        "logs/filter_test_design/{model}.log",
    benchmark:
        "benchmarks/rules/filter_test_design/{model}.tsv"


rule split_dataset:
    input:
        dataset="results/{model}/dataset.parquet",
        # the independent test set, where the entry has one (test_design)
        test_dataset=independent_test_set,
    output:
        split="results/{model}/split/split.parquet",
        train="results/{model}/split/train.parquet",
        test="results/{model}/split/test.parquet",
        design_test="results/{model}/split/design_test.parquet",
        sizes="results/{model}/split/training_sizes.json",
    params:
        test_fraction=CONFIG["split"]["test_fraction"],
        training_sizes=CONFIG["split"]["training_sizes"],
        train_on=CONFIG["filter"]["train_on"],
        seed=lambda wildcards: model_settings(CONFIG, wildcards.model).split_seed,
        # nested training subsets in the design's order where its prefixes are designs too
        ordered=lambda wildcards: model_settings(CONFIG, wildcards.model).design_scheme
        in ("sobol", "adaptive"),
    log:
        "logs/split_dataset/{model}.log",
    benchmark:
        "benchmarks/rules/split_dataset/{model}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("split_dataset", "mem_mb"),
        runtime=measured("split_dataset", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/split_dataset.py"

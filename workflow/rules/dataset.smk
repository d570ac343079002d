register_targets(dataset_targets)  # workflow/rules/common.smk


rule filter_physiological:
    input:
        simulations="results/{entry}/simulations.parquet",
        status="results/{entry}/status_counts.csv",
        space=space_file,
    output:
        dataset="results/{entry}/dataset.parquet",
        report=report(
            "results/{entry}/filter/removed.csv",
            caption="../report/filter_physiological.rst",
            category="Datasets",
            subcategory="{entry}",
        ),
        figure=report(
            "results/{entry}/filter/removed.png",
            caption="../report/filter_physiological.rst",
            category="Datasets",
            subcategory="{entry}",
        ),
    params:
        settings=settings_of("filter_ranges"),
    log:
        "logs/filter_physiological/{entry}.log",
    benchmark:
        "benchmarks/rules/filter_physiological/{entry}.tsv"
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
        simulations="results/{entry}/test_design/simulations.parquet",
        status="results/{entry}/test_design/status_counts.csv",
        space=space_file,
    output:
        dataset="results/{entry}/test_design/dataset.parquet",
        report="results/{entry}/test_design/filter/removed.csv",
        figure="results/{entry}/test_design/filter/removed.png",
    log:
        "logs/filter_test_design/{entry}.log",
    benchmark:
        "benchmarks/rules/filter_test_design/{entry}.tsv"


rule split_dataset:
    input:
        dataset="results/{entry}/dataset.parquet",
        # the independent test set, where the entry has one (test_design)
        test_dataset=independent_test_set,
    output:
        split="results/{entry}/split/split.parquet",
        train="results/{entry}/split/train.parquet",
        test="results/{entry}/split/test.parquet",
        design_test="results/{entry}/split/design_test.parquet",
        sizes="results/{entry}/split/training_sizes.json",
    params:
        test_fraction=CONFIG["split"]["test_fraction"],
        training_sizes=CONFIG["split"]["training_sizes"],
        train_on=CONFIG["filter"]["train_on"],
        seed=lambda wildcards: model_settings(CONFIG, wildcards.entry).split_seed,
        # nested training subsets in the design's order where its prefixes are designs too
        ordered=lambda wildcards: model_settings(CONFIG, wildcards.entry).design_scheme
        in ("sobol", "adaptive"),
    log:
        "logs/split_dataset/{entry}.log",
    benchmark:
        "benchmarks/rules/split_dataset/{entry}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("split_dataset", "mem_mb"),
        runtime=measured("split_dataset", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/split_dataset.py"

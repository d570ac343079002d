localrules:
    sample_test_design,


rule sample_design:
    input:
        space=space_file,
    output:
        design="results/{entry}/design.parquet",
        metadata="results/{entry}/design.json",
    params:
        settings=settings_of(
            "base_samples", "second_order", "sampling_seed", "design_scheme", "design_runs"
        ),
    log:
        "logs/sample_design/{entry}.log",
    wildcard_constraints:
        entry=SAMPLED_ENTRIES,
    benchmark:
        "benchmarks/rules/sample_design/{entry}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("sample_design", "mem_mb"),
        runtime=measured("sample_design", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/sample_design.py"


rule sample_test_design:
    input:
        space=space_file,
    output:
        design="results/{entry}/test_design/design.parquet",
        metadata="results/{entry}/test_design/design.json",
    params:
        settings=settings_of(
            "test_design", "test_seed", "base_samples", "second_order", "design_scheme",
            "design_runs", "adaptive",
        ),
        test_fraction=CONFIG["split"]["test_fraction"],
    log:
        "logs/sample_test_design/{entry}.log",
    benchmark:
        "benchmarks/rules/sample_test_design/{entry}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        # a light job, not in the measured table before the test sets' first full study
        mem_mb=grow(1000),
        runtime=grow(10),
    conda:
        CONDA_ENV
    script:
        "../scripts/sample_test_design.py"

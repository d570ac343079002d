rule sample_design:
    input:
        space=space_file,
    output:
        design="results/{model}/design.parquet",
        metadata="results/{model}/design.json",
    params:
        settings=settings_of("base_samples", "second_order", "sampling_seed"),
    log:
        "logs/sample_design/{model}.log",
    benchmark:
        "benchmarks/rules/sample_design/{model}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("sample_design", "mem_mb"),
        runtime=measured("sample_design", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/sample_design.py"

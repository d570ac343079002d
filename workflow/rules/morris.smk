register_targets(morris_targets)  # workflow/rules/common.smk


rule morris_screening:
    input:
        space=space_file,
    output:
        ranking=report(
            "results/{entry}/morris/{variant}/ranking.csv",
            caption="../report/morris_screening.rst",
            category="Morris screening",
        ),
        figure=report(
            "results/{entry}/morris/{variant}/ranking.png",
            caption="../report/morris_screening.rst",
            category="Morris screening",
        ),
    params:
        settings=settings_of(),
        morris=morris_settings,
    log:
        "logs/morris_screening/{entry}/{variant}.log",
    benchmark:
        "benchmarks/rules/morris_screening/{entry}/{variant}.tsv"
    threads: CONFIG["morris"]["threads"]
    resources:
        mem_mb=measured("morris_screening", "mem_mb"),
        runtime=measured("morris_screening", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/morris_screening.py"

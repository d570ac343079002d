rule morris_screening:
    input:
        space=space_file,
    output:
        ranking=report(
            "results/{model}/morris/{variant}/ranking.csv",
            caption="../report/morris.rst",
            category="Morris screening",
        ),
        figure=report(
            "results/{model}/morris/{variant}/ranking.png",
            caption="../report/morris.rst",
            category="Morris screening",
        ),
    params:
        settings=settings_of,
        morris=CONFIG["morris"],
        master_seed=CONFIG["seed"],
    log:
        "logs/morris/{model}_{variant}.log",
    benchmark:
        "benchmarks/rules/morris/{model}_{variant}.tsv"
    threads: 2
    resources:
        mem_mb=2000,
        runtime=30,
    conda:
        "../../envs/metacirc.yaml"
    script:
        "../scripts/morris_screening.py"

# The synthetic inverse check of each entry on its differentiable metamodel.

register_targets(inverse_targets)  # workflow/rules/common.smk


rule inverse_problems:
    input:
        train="results/{model}/split/train.parquet",
        test="results/{model}/split/test.parquet",
        space=space_file,
        surrogate=inverse_surrogate,
    output:
        errors=report(
            "results/{model}/inverse/errors.csv",
            caption="../report/inverse_problems_errors.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "table": "errors (% of range)"},
        ),
        latex="results/{model}/inverse/errors.tex",
        estimates="results/{model}/inverse/estimates.csv",
        timing="results/{model}/inverse/timing.json",
        resimulated=report(
            "results/{model}/inverse/resimulated.csv",
            caption="../report/inverse_problems_resimulated.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "table": "0D re-simulation"},
        ),
        history=report(
            "results/{model}/inverse/history.png",
            caption="../report/inverse_problems_history.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "parameters against iterations"},
        ),
        recovered=report(
            "results/{model}/inverse/recovered.png",
            caption="../report/inverse_problems_recovered.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "recovered against true"},
        ),
        pdfs=["results/{model}/inverse/history.pdf", "results/{model}/inverse/recovered.pdf"],
    params:
        settings=settings_of(),
        inverse=inverse_options,
    log:
        "logs/inverse_problems/{model}.log",
    benchmark:
        "benchmarks/rules/inverse_problems/{model}.tsv"
    threads: CONFIG["surrogates"]["threads"]
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("inverse_problems", "mem_mb"),
        runtime=measured("inverse_problems", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/inverse_problems.py"

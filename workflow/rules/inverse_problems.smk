# The synthetic inverse check of each entry on its differentiable metamodel.

register_targets(inverse_targets)  # workflow/rules/common.smk


rule inverse_problems:
    input:
        train="results/{entry}/split/train.parquet",
        test="results/{entry}/split/test.parquet",
        space=space_file,
        surrogate=inverse_surrogate,
    output:
        errors=report(
            "results/{entry}/inverse/errors.csv",
            caption="../report/inverse_problems_errors.rst",
            category="Inverse problems",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "errors (% of range)"},
        ),
        latex="results/{entry}/inverse/errors.tex",
        estimates="results/{entry}/inverse/estimates.csv",
        timing="results/{entry}/inverse/timing.json",
        resimulated=report(
            "results/{entry}/inverse/resimulated.csv",
            caption="../report/inverse_problems_resimulated.rst",
            category="Inverse problems",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "0D re-simulation"},
        ),
        history=report(
            "results/{entry}/inverse/history.png",
            caption="../report/inverse_problems_history.rst",
            category="Inverse problems",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "parameters against iterations"},
        ),
        recovered=report(
            "results/{entry}/inverse/recovered.png",
            caption="../report/inverse_problems_recovered.rst",
            category="Inverse problems",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "recovered against true"},
        ),
        pdfs=["results/{entry}/inverse/history.pdf", "results/{entry}/inverse/recovered.pdf"],
    params:
        settings=settings_of(),
        inverse=inverse_options,
    log:
        "logs/inverse_problems/{entry}.log",
    benchmark:
        "benchmarks/rules/inverse_problems/{entry}.tsv"
    threads: CONFIG["surrogates"]["threads"]
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("inverse_problems", "mem_mb"),
        runtime=measured("inverse_problems", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/inverse_problems.py"

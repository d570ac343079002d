# What every stage cost: 0D runs, fits, applications.

register_targets(["results/costs/cost.csv", "results/costs/cost_models.csv"])

localrules:
    cost_tables,


rule cost_tables:
    input:
        unpack(cost_inputs),
    output:
        cost=report(
            "results/costs/cost.csv",
            caption="../report/cost_tables.rst",
            category="Costs",
            labels={"table": "metamodel tasks (CSV)"},
        ),
        cost_tex="results/costs/cost.tex",
        cost_models=report(
            "results/costs/cost_models.csv",
            caption="../report/cost_tables_models.rst",
            category="Costs",
            labels={"table": "0D model tasks (CSV)"},
        ),
        cost_models_tex="results/costs/cost_models.tex",
    params:
        entries=cost_entries,
    log:
        "logs/cost_tables/costs.log",
    threads: 1
    resources:
        mem_mb=grow(1000),
        runtime=grow(10),
    conda:
        CONDA_ENV
    script:
        "../scripts/cost_tables.py"

# Sobol' indices three ways (0D design, metamodels, PCE) and the signal's indices.

register_targets(sensitivity_targets)  # workflow/rules/common.smk

localrules:
    plot_signal_sensitivity,


rule sensitivity_analysis:
    input:
        design="results/{model}/design.parquet",
        design_info="results/{model}/design.json",
        simulations="results/{model}/simulations.parquet",
        space=space_file,
        surrogates=sensitivity_surrogates,
    output:
        table=report(
            "results/{model}/sensitivity/sobol.csv",
            caption="../report/sensitivity_analysis_table.rst",
            category="Sensitivity",
            subcategory="{model}",
            labels={"model": "{model}", "table": "Sobol' indices (CSV)"},
        ),
        latex="results/{model}/sensitivity/sobol.tex",
        agreement="results/{model}/sensitivity/agreement.csv",
        blocks="results/{model}/sensitivity/blocks.json",
        heatmap=report(
            "results/{model}/sensitivity/heatmap.png",
            caption="../report/sensitivity_analysis_heatmap.rst",
            category="Sensitivity",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "ST heat maps"},
        ),
        bars=report(
            "results/{model}/sensitivity/bars.png",
            caption="../report/sensitivity_analysis_bars.rst",
            category="Sensitivity",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "bar chart"},
        ),
        pdfs=["results/{model}/sensitivity/heatmap.pdf", "results/{model}/sensitivity/bars.pdf"],
        signal="results/{model}/sensitivity/signal_sobol.parquet",
    params:
        settings=settings_of("second_order", "design_scheme"),
        sensitivity=sensitivity_params,
        threads=CONFIG["surrogates"]["threads"],
    log:
        "logs/sensitivity_analysis/{model}.log",
    benchmark:
        "benchmarks/rules/sensitivity_analysis/{model}.tsv"
    threads: CONFIG["surrogates"]["threads"]
    resources:
        mem_mb=measured("sensitivity_analysis", "mem_mb"),
        runtime=measured("sensitivity_analysis", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/sensitivity_analysis.py"


rule plot_signal_sensitivity:
    input:
        signal="results/{model}/sensitivity/signal_sobol.parquet",
        space=space_file,
    output:
        figure=report(
            "results/{model}/sensitivity/signal_indices.png",
            caption="../report/plot_signal_sensitivity.rst",
            category="Sensitivity",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "indices against time"},
        ),
        pdf="results/{model}/sensitivity/signal_indices.pdf",
    params:
        settings=settings_of(),
    log:
        "logs/plot_signal_sensitivity/{model}.log",
    threads: 1
    resources:
        mem_mb=grow(2000),
        runtime=grow(10),
    conda:
        CONDA_ENV
    script:
        "../scripts/plot_signal_sensitivity.py"

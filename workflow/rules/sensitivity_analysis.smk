# Sobol' indices three ways (0D design, metamodels, PCE) and the signal's indices.

register_targets(sensitivity_targets)  # workflow/rules/common.smk

localrules:
    plot_signal_sensitivity,


rule sensitivity_analysis:
    input:
        design="results/{entry}/design.parquet",
        design_info="results/{entry}/design.json",
        simulations="results/{entry}/simulations.parquet",
        space=space_file,
        surrogates=sensitivity_surrogates,
    output:
        table=report(
            "results/{entry}/sensitivity/sobol.csv",
            caption="../report/sensitivity_analysis_table.rst",
            category="Sensitivity",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "Sobol' indices (CSV)"},
        ),
        latex="results/{entry}/sensitivity/sobol.tex",
        agreement="results/{entry}/sensitivity/agreement.csv",
        blocks="results/{entry}/sensitivity/blocks.json",
        heatmap=report(
            "results/{entry}/sensitivity/heatmap.png",
            caption="../report/sensitivity_analysis_heatmap.rst",
            category="Sensitivity",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "ST heat maps"},
        ),
        bars=report(
            "results/{entry}/sensitivity/bars.png",
            caption="../report/sensitivity_analysis_bars.rst",
            category="Sensitivity",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "bar chart"},
        ),
        pdfs=["results/{entry}/sensitivity/heatmap.pdf", "results/{entry}/sensitivity/bars.pdf"],
        signal="results/{entry}/sensitivity/signal_sobol.parquet",
    params:
        settings=settings_of("second_order", "design_scheme"),
        sensitivity=sensitivity_params,
        threads=CONFIG["surrogates"]["threads"],
    log:
        "logs/sensitivity_analysis/{entry}.log",
    benchmark:
        "benchmarks/rules/sensitivity_analysis/{entry}.tsv"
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
        signal="results/{entry}/sensitivity/signal_sobol.parquet",
        space=space_file,
    output:
        figure=report(
            "results/{entry}/sensitivity/signal_indices.png",
            caption="../report/plot_signal_sensitivity.rst",
            category="Sensitivity",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "indices against time"},
        ),
        pdf="results/{entry}/sensitivity/signal_indices.pdf",
    params:
        settings=settings_of(),
    log:
        "logs/plot_signal_sensitivity/{entry}.log",
    threads: 1
    resources:
        mem_mb=grow(2000),
        runtime=grow(10),
    conda:
        CONDA_ENV
    script:
        "../scripts/plot_signal_sensitivity.py"

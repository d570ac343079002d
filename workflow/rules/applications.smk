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
            caption="../report/sobol_table.rst",
            category="Sensitivity",
            subcategory="{model}",
            labels={"model": "{model}", "table": "Sobol' indices (CSV)"},
        ),
        latex="results/{model}/sensitivity/sobol.tex",
        agreement="results/{model}/sensitivity/agreement.csv",
        blocks="results/{model}/sensitivity/blocks.json",
        heatmap=report(
            "results/{model}/sensitivity/heatmap.png",
            caption="../report/sobol_heatmap.rst",
            category="Sensitivity",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "ST heat maps"},
        ),
        bars=report(
            "results/{model}/sensitivity/bars.png",
            caption="../report/sobol_bars.rst",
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
            caption="../report/sobol_signal.rst",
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


rule inverse_problems:
    input:
        train="results/{model}/split/train.parquet",
        test="results/{model}/split/test.parquet",
        space=space_file,
        surrogate=inverse_surrogate,
    output:
        errors=report(
            "results/{model}/inverse/errors.csv",
            caption="../report/inverse_errors.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "table": "errors (% of range)"},
        ),
        latex="results/{model}/inverse/errors.tex",
        estimates="results/{model}/inverse/estimates.csv",
        timing="results/{model}/inverse/timing.json",
        resimulated=report(
            "results/{model}/inverse/resimulated.csv",
            caption="../report/inverse_resimulated.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "table": "0D re-simulation"},
        ),
        history=report(
            "results/{model}/inverse/history.png",
            caption="../report/inverse_history.rst",
            category="Inverse problems",
            subcategory="{model}",
            labels={"model": "{model}", "figure": "parameters against iterations"},
        ),
        recovered=report(
            "results/{model}/inverse/recovered.png",
            caption="../report/inverse_recovered.rst",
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


rule patient_uq:
    input:
        pre_surrogate=uq_surrogate("pre_model"),
        post_surrogate=uq_surrogate("post_model"),
        pre_train=f"results/{UQ['pre_model']}/split/train.parquet",
        pre_space=space_file_of(CONFIG, UQ["pre_model"]),
        post_space=space_file_of(CONFIG, UQ["post_model"]),
    output:
        **uq_outputs(),
    params:
        pre=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["pre_model"])),
        post=lambda wildcards: dataclasses.asdict(model_settings(CONFIG, UQ["post_model"])),
        uq=UQ,
        solver={k: CONFIG["inverse"][k] for k in ("starts", "iterations", "learning_rate", "tolerance", "patience")},
        seed=derive_seed(CONFIG["seed"], "uq"),
    log:
        "logs/patient_uq/uq.log",
    benchmark:
        "benchmarks/rules/patient_uq/uq.tsv"
    threads: UQ["threads"]
    # the posterior waits for this job; started as soon as its networks exist, the two run
    # beside the other fits instead of alone at the end of the study
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=measured("patient_uq", "mem_mb"),
        runtime=measured("patient_uq", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/patient_uq.py"


rule cost_tables:
    input:
        unpack(cost_inputs),
    output:
        cost=report(
            "results/costs/cost.csv",
            caption="../report/cost.rst",
            category="Costs",
            labels={"table": "metamodel tasks (CSV)"},
        ),
        cost_tex="results/costs/cost.tex",
        cost_models=report(
            "results/costs/cost_models.csv",
            caption="../report/cost_models.rst",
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


rule record_provenance:
    output:
        config=report(
            "results/study/config.yaml",
            caption="../report/study_config.rst",
            category="Study",
            labels={"table": "study config"},
        ),
        versions=report(
            "results/study/software.csv",
            caption="../report/software.rst",
            category="Study",
            labels={"table": "software versions"},
        ),
    params:
        config=CONFIG,
    log:
        "logs/record_provenance/provenance.log",
    threads: 1
    resources:
        mem_mb=grow(500),
        runtime=grow(5),
    conda:
        CONDA_ENV
    script:
        "../scripts/record_provenance.py"

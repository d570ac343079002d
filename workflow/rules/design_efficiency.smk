# Runs against accuracy (the `efficiency` section, off by default): per study entry, the
# test-set accuracy of the study's NN against the number of 0D runs of an adaptive design,
# a scrambled Sobol' design and rows of the entry's Saltelli design
# (workflow/metacirc/design_efficiency.py). One job per entry runs its own designs: the 0D
# runs of a built-in model in its batched solver, a user model's on the job's threads (its
# adaptive waves need the runs before them, so they cannot be shard jobs of a DAG known in
# advance). An entry whose own design is Saltelli lends its simulated rows.


register_targets(design_efficiency_targets)  # design_efficiency_common.smk


rule design_efficiency:
    input:
        unpack(efficiency_inputs),
    output:
        table=report(
            "results/{entry}/design/efficiency.csv",
            caption="../report/design_efficiency.rst",
            category="Datasets",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "runs against accuracy"},
        ),
        per_seed="results/{entry}/design/efficiency_seeds.csv",
        figure=report(
            "results/{entry}/design/efficiency.png",
            caption="../report/design_efficiency.rst",
            category="Datasets",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "runs against accuracy"},
        ),
    params:
        settings=settings_of("filter_ranges", "base_samples", "second_order", "sampling_seed"),
        efficiency=efficiency_params,
    log:
        "logs/design_efficiency/{entry}.log",
    benchmark:
        "benchmarks/rules/design_efficiency/{entry}.tsv"
    # the NN fits and the adaptive proposals run on one thread (the same numbers whatever
    # --cores); the 0D runs on efficiency.threads
    threads: CONFIG["efficiency"]["threads"]
    priority: APPLICATION_PRIORITY
    resources:
        mem_mb=grow(4000),
        runtime=grow(60),
    conda:
        CONDA_ENV
    script:
        "../scripts/design_efficiency.py"

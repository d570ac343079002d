# Adaptive designs (models.<entry>.design.scheme: adaptive): waves of 0D runs, each wave's
# design proposed from all runs before it (workflow/metacirc/adaptive.py), simulated in
# shards by the same jobs as any design, then assembled into the entry's design and
# simulations. The number of waves is fixed by the budget, so the DAG is known before any
# job runs; a wave after the design stopped (its target met) proposes no run.


localrules:
    scatter_wave,
    merge_wave_shards,
    assemble_waves,


rule propose_wave:
    input:
        space=space_file,
        simulations=wave_inputs("simulations.parquet"),
        summaries=wave_inputs("wave.json"),
        # the independent test set measures each later wave's emulator (where the entry has
        # one); wave 0 is a space-filling design with no emulator, so it starts before the
        # test set is simulated
        test_dataset=lambda wildcards: (
            f"results/{wildcards.entry}/test_design/dataset.parquet"
            if has_test_design(wildcards.entry) and int(wildcards.wave) > 0 else []
        ),
    output:
        design="results/{entry}/waves/{wave}/design.parquet",
        summary="results/{entry}/waves/{wave}/wave.json",
    params:
        settings=settings_of("filter_ranges"),
        wave=adaptive_params,
    log:
        "logs/propose_wave/{entry}/{wave}.log",
    benchmark:
        "benchmarks/rules/propose_wave/{entry}/{wave}.tsv"
    # one thread: the GP fits and the forest give the same wave bit for bit whatever --cores
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=grow(2000),
        runtime=grow(30),
    conda:
        CONDA_ENV
    script:
        "../scripts/propose_wave.py"


use rule scatter_design as scatter_wave with:
    input:
        design="results/{entry}/waves/{wave}/design.parquet",
    output:
        scatter.simulate("results/{{entry}}/waves/{{wave}}/shards/{scatteritem}.design.parquet"),
    log:
        "logs/scatter_wave/{entry}/{wave}.log",
    benchmark:
        "benchmarks/rules/scatter_wave/{entry}/{wave}.tsv"


use rule simulate_shard as simulate_wave_shard with:
    input:
        design="results/{entry}/waves/{wave}/shards/{scatteritem}.design.parquet",
        space=space_file,
        simulator=user_shard_needs,
    output:
        "results/{entry}/waves/{wave}/shards/{scatteritem}.parquet",
    log:
        "logs/simulate_wave_shard/{entry}/{wave}/{scatteritem}.log",
    benchmark:
        "benchmarks/rules/simulate_wave_shard/{entry}/{wave}/{scatteritem}.tsv"


use rule merge_shards as merge_wave_shards with:
    input:
        gather.simulate("results/{{entry}}/waves/{{wave}}/shards/{scatteritem}.parquet"),
    output:
        simulations="results/{entry}/waves/{wave}/simulations.parquet",
        status="results/{entry}/waves/{wave}/status_counts.csv",
    log:
        "logs/merge_wave_shards/{entry}/{wave}.log",
    wildcard_constraints:
        entry=ALL_ENTRIES,
    benchmark:
        "benchmarks/rules/merge_wave_shards/{entry}/{wave}.tsv"


rule assemble_waves:
    input:
        designs=lambda wildcards: [f"results/{wildcards.entry}/waves/{k}/design.parquet"
                                   for k in range(adaptive_waves(wildcards.entry))],
        simulations=lambda wildcards: [f"results/{wildcards.entry}/waves/{k}/simulations.parquet"
                                       for k in range(adaptive_waves(wildcards.entry))],
        summaries=lambda wildcards: [f"results/{wildcards.entry}/waves/{k}/wave.json"
                                     for k in range(adaptive_waves(wildcards.entry))],
        space=space_file,
    output:
        design="results/{entry}/design.parquet",
        metadata="results/{entry}/design.json",
        simulations="results/{entry}/simulations.parquet",
        status=report(
            "results/{entry}/status_counts.csv",
            caption="../report/merge_shards.rst",
            category="Datasets",
            subcategory="{entry}",
        ),
        waves=report(
            "results/{entry}/design/waves.csv",
            caption="../report/assemble_waves.rst",
            category="Datasets",
            subcategory="{entry}",
            labels={"model": "{entry}", "table": "adaptive waves"},
        ),
        figure=report(
            "results/{entry}/design/waves.png",
            caption="../report/assemble_waves.rst",
            category="Datasets",
            subcategory="{entry}",
            labels={"model": "{entry}", "figure": "adaptive waves"},
        ),
    params:
        settings=settings_of("sampling_seed", "adaptive"),
    log:
        "logs/assemble_waves/{entry}.log",
    benchmark:
        "benchmarks/rules/assemble_waves/{entry}.tsv"
    wildcard_constraints:
        entry=ADAPTIVE_ENTRIES,
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=grow(2000),
        runtime=grow(10),
    conda:
        CONDA_ENV
    script:
        "../scripts/assemble_waves.py"

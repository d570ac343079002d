# The study's (or the measured) requests of a simulation shard; a user entry may set its own.
SHARD_MEM_MB = measured("simulate_shard", "mem_mb", "simulation.mem_mb")
SHARD_RUNTIME_MIN = measured("simulate_shard", "runtime", "simulation.runtime_min")


localrules:
    scatter_design,
    merge_shards,
    scatter_test_design,
    merge_test_shards,


rule scatter_design:
    input:
        design="results/{entry}/design.parquet",
    output:
        scatter.simulate("results/{{entry}}/shards/{scatteritem}.design.parquet"),
    log:
        "logs/scatter_design/{entry}.log",
    benchmark:
        "benchmarks/rules/scatter_design/{entry}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("scatter_design", "mem_mb"),
        runtime=measured("scatter_design", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/scatter_design.py"


rule simulate_shard:
    input:
        design="results/{entry}/shards/{scatteritem}.design.parquet",
        space=space_file,
        # a user entry's build and environment (workflow/rules/user_models.smk)
        simulator=user_shard_needs,
    output:
        "results/{entry}/shards/{scatteritem}.parquet",
    params:
        # simulation.batch_size is no param: the script reads it from the config, so that
        # changing it (results do not depend on it) reruns nothing
        settings=settings_of(),
    log:
        "logs/simulate_shard/{entry}/{scatteritem}.log",
    benchmark:
        "benchmarks/rules/simulate_shard/{entry}/{scatteritem}.tsv"
    # a user entry's simulator.threads / mem_mb / runtime_min win over the study's
    threads: user_shard_threads
    priority: DATA_PRIORITY
    resources:
        mem_mb=user_shard_request("mem_mb", SHARD_MEM_MB),
        runtime=user_shard_request("runtime_min", SHARD_RUNTIME_MIN),
    conda:
        CONDA_ENV
    script:
        "../scripts/simulate_shard.py"


rule merge_shards:
    input:
        gather.simulate("results/{{entry}}/shards/{scatteritem}.parquet"),
    output:
        simulations="results/{entry}/simulations.parquet",
        status=report(
            "results/{entry}/status_counts.csv",
            caption="../report/merge_shards.rst",
            category="Datasets",
            subcategory="{entry}",
        ),
    log:
        "logs/merge_shards/{entry}.log",
    wildcard_constraints:
        entry=SAMPLED_ENTRIES,
    benchmark:
        "benchmarks/rules/merge_shards/{entry}.tsv"
    threads: 1
    priority: DATA_PRIORITY
    resources:
        mem_mb=measured("merge_shards", "mem_mb"),
        runtime=measured("merge_shards", "runtime"),
    conda:
        CONDA_ENV
    script:
        "../scripts/merge_shards.py"


# The independent test set (test_design) is simulated by the same jobs, in shards of its own.
use rule scatter_design as scatter_test_design with:
    input:
        design="results/{entry}/test_design/design.parquet",
    output:
        scatter.simulate("results/{{entry}}/test_design/shards/{scatteritem}.design.parquet"),
    log:
        "logs/scatter_test_design/{entry}.log",
    benchmark:
        "benchmarks/rules/scatter_test_design/{entry}.tsv"


use rule simulate_shard as simulate_test_shard with:
    input:
        design="results/{entry}/test_design/shards/{scatteritem}.design.parquet",
        space=space_file,
        simulator=user_shard_needs,
    output:
        "results/{entry}/test_design/shards/{scatteritem}.parquet",
    log:
        "logs/simulate_test_shard/{entry}/{scatteritem}.log",
    benchmark:
        "benchmarks/rules/simulate_test_shard/{entry}/{scatteritem}.tsv"


use rule merge_shards as merge_test_shards with:
    input:
        gather.simulate("results/{{entry}}/test_design/shards/{scatteritem}.parquet"),
    output:
        simulations="results/{entry}/test_design/simulations.parquet",
        status="results/{entry}/test_design/status_counts.csv",
    log:
        "logs/merge_test_shards/{entry}.log",
    wildcard_constraints:
        entry=ALL_ENTRIES,
    benchmark:
        "benchmarks/rules/merge_test_shards/{entry}.tsv"

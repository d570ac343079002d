# User models (study entries with a `simulator:` block): the program's build and the
# simulator's own virtual environment, each made once per entry, before its first shard
# (simulate_shard lists their markers as inputs). The logic is in metacirc.models.user.build
# (build_simulator, build_environment); the helpers in user_models_common.smk.


rule build_simulator:
    input:
        user_build_needs,
    output:
        user_marker("{entry}", "build"),
    params:
        block=user_rule_params,
    log:
        "logs/build_simulator/{entry}.log",
    threads: 1
    resources:
        mem_mb=grow(2000),
        runtime=grow(30),
    conda:
        CONDA_ENV
    script:
        "../scripts/build_simulator.py"


# A local job: pip downloads from the package index, and cluster compute nodes often have
# no internet access; the environment lands on the shared file system, where the shards'
# jobs find it. It is built once per entry, not once per shard.
rule build_environment:
    input:
        user_environment_needs,
    output:
        user_marker("{entry}", "env"),
    params:
        block=user_rule_params,
    log:
        "logs/build_environment/{entry}.log",
    localrule: True
    threads: 1
    resources:
        mem_mb=grow(2000),
        runtime=grow(60),
    conda:
        CONDA_ENV
    script:
        "../scripts/build_environment.py"

# User models (study entries with a `simulator:` block): the program's build and the
# simulator's own virtual environment, each made once per entry, before its first shard
# (simulate_shard lists their markers as inputs). The logic is in
# metacirc.models.simulator (build_simulator, build_environment, shard_needs, ...).

from metacirc.models import simulator as user_simulator


rule build_simulator:
    input:
        lambda wildcards: user_simulator.build_needs(
            CONFIG, wildcards.model, space_file(wildcards)
        ),
    output:
        "results/{model}/simulator/build/.built",
    params:
        block=lambda wildcards: user_simulator.rule_block(CONFIG, wildcards.model),
    log:
        "logs/build_simulator/{model}.log",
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
        lambda wildcards: user_simulator.environment_needs(CONFIG, wildcards.model),
    output:
        "results/{model}/simulator/env/.built",
    params:
        block=lambda wildcards: user_simulator.rule_block(CONFIG, wildcards.model),
    log:
        "logs/build_environment/{model}.log",
    localrule: True
    threads: 1
    resources:
        mem_mb=grow(2000),
        runtime=grow(60),
    conda:
        CONDA_ENV
    script:
        "../scripts/build_environment.py"

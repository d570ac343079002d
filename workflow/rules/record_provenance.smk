# The study's settled config and the software versions it ran with.

register_targets(["results/study/config.yaml", "results/study/software.csv"])

localrules:
    record_provenance,


rule record_provenance:
    output:
        config=report(
            "results/study/config.yaml",
            caption="../report/record_provenance_config.rst",
            category="Study",
            labels={"table": "study config"},
        ),
        versions=report(
            "results/study/software.csv",
            caption="../report/record_provenance_software.rst",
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

# metacirc: 0D cardiovascular models -> datasets -> metamodels -> SA, inverse problems, UQ.
# This file is a table of contents; the rules live in workflow/rules, their logic in the
# metacirc package (workflow/metacirc).

import sys
from pathlib import Path

from snakemake.utils import min_version

min_version("9.0")

# The metacirc package of this checkout, for this file and every job: Snakemake hands this
# process's sys.path on to each script job, so a job in the conda environment
# (envs/metacirc.yaml, `--sdm conda`) imports the package without installing it.
sys.path.insert(0, str(Path(workflow.basedir) / "workflow"))

from metacirc.study.schema import check_yaml_syntax  # noqa: E402

# A YAML syntax error in the study config: its file, line and column, not Snakemake's
# "not valid JSON or YAML".
check_yaml_syntax("config/config.yaml")


configfile: "config/config.yaml"


# The study is validated against workflow/schemas/config.schema.yaml in
# workflow/rules/common.smk (metacirc.study.schema.validate_config), which lists every error with
# its field and what it allows, before any job runs.


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/sample.smk"
include: "workflow/rules/user_models.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/adaptive.smk"
include: "workflow/rules/dataset.smk"
include: "workflow/rules/surrogates.smk"
include: "workflow/rules/applications.smk"
include: "workflow/rules/morris.smk"
include: "workflow/rules/uncertainty.smk"
include: "workflow/rules/posterior.smk"
include: "workflow/rules/history_matching.smk"


# Light jobs run on the submitting machine, not as cluster jobs.
localrules:
    all,
    scatter_design,
    merge_shards,
    plot_signal_sensitivity,
    cost_tables,
    record_provenance,
    sample_test_design,
    scatter_test_design,
    merge_test_shards,
    scatter_wave,
    merge_wave_shards,
    assemble_waves,
    compare_history_matching,


rule all:
    input:
        all_targets(),
    default_target: True

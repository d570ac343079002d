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


# Every other rule file: the helpers (*_common.smk) first, then the stages, each group in
# name order, so that a new stage's rule file needs no line here (a rule file that builds
# on another's rules with `use rule` sorts after it: simulate_waves.smk after simulate.smk).
RULES = Path(workflow.basedir) / "workflow" / "rules"
HELPERS = sorted(RULES.glob("*_common.smk"))
for rule_file in HELPERS + sorted(set(RULES.glob("*.smk")) - set(HELPERS) - {RULES / "common.smk"}):

    include: rule_file


# Light jobs run on the submitting machine, not as cluster jobs (each rule file names its
# own).
localrules:
    all,


rule all:
    input:
        all_targets(),
    default_target: True

# SLURM: `snakemake --workflow-profile workflow/profiles/slurm`
# for snakemake-executor-plugin-slurm 2.8.0 (pinned in envs/requirements.txt), run from the
# login node. tests/test_slurm.py runs a study through this profile on a real one-node SLURM.
#
# Site settings (uncomment and edit, or give them on the command line):
#   account    default-resources: slurm_account   | --default-resources slurm_account=ACCOUNT
#   partition  default-resources: slurm_partition | --default-resources slurm_partition=NAME
#   QoS        slurm-qos                          | --slurm-qos NAME
# A `--default-resources` on the command line replaces the whole `default-resources` below;
# that is harmless, since every rule declares its own mem_mb and runtime.
# With no account, the plugin tries to guess one (from `sacct`) and otherwise submits without
# `-A` (the cluster's default account); no placeholder value is needed. (2.8.0 accepts
# `--slurm-no-account` but does not read it: leaving slurm_account unset is what counts.)
# With no partition, jobs go to the cluster's default partition (marked `*` by `sinfo`).
# Clusters without slurmdbd (`sacct` says "accounting storage is disabled"): add
# `--slurm-status-command squeue`, or 2.8.0 never sees a job end and waits forever; squeue
# must keep finished jobs 3 x 40 s, so the cluster's MinJobAge must be at least 120 s.
#
# Jobs: threads come from the rules and the study config. mem_mb and runtime (minutes) of
# every rule with a `benchmark:` come from workflow/resources.yaml: the default study's
# measured peak memory and wall time with a margin (python -m metacirc.cluster_resources
# benchmarks/rules -o workflow/resources.yaml regenerates it after a full run). A study's
# `simulation: mem_mb, runtime_min` and `surrogates: mem_mb, runtime_min`, where given,
# replace the table for the shards and the fits (a study much larger than the default).
# `snakemake -n --workflow-profile workflow/profiles/slurm` prints every job's resources:
# what would be submitted. The light rules named by `localrules:` (scatter, merge, plots,
# `all`) run on the login node, at most `local-cores` at a time. A job that fails (killed
# over its memory or time limit, say) is resubmitted up to `retries` times with `attempt`
# raised, and mem_mb and runtime are the attempt-1 request times `attempt` (x2, then x3).
# Per-rule overrides for a site (a number replaces the growth with `attempt`; an expression
# may use `attempt`, e.g. simulate_shard:mem_mb='8000*attempt'), e.g. a long partition and
# more time for the shards:
#   --set-resources simulate_shard:slurm_partition=long simulate_shard:runtime=240
executor: slurm
jobs: 100
latency-wait: 60
rerun-incomplete: true
keep-going: true
retries: 2
show-failed-logs: true
printshellcmds: true
local-cores: 2
default-resources:
  mem_mb: 2000
  runtime: 60
  # slurm_account: "my_project"
  # slurm_partition: "compute"
# slurm-qos: "normal"

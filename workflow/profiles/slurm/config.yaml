# SLURM: `snakemake --workflow-profile workflow/profiles/slurm`
# (needs snakemake-executor-plugin-slurm, pinned in envs/requirements.txt).
# Each rule declares threads, mem_mb and runtime (minutes); these are the cluster-wide
# defaults and knobs. Set your account and partition here or with --default-resources.
executor: slurm
jobs: 100
latency-wait: 60
rerun-incomplete: true
keep-going: true
retries: 1
show-failed-logs: true
default-resources:
  slurm_partition: "compute"
  slurm_account: ""
  mem_mb: 2000
  runtime: 60
set-threads:
  simulate_shard: 4
set-resources:
  simulate_shard:
    cpus_per_task: 4
    mem_mb: 4000
    runtime: 120

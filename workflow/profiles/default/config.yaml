# Local runs: plain `snakemake` (and `make run`) loads this profile by itself, through the
# link profiles -> workflow/profiles at the top level (Snakemake looks for profiles/default
# in the working directory and beside the Snakefile). `--workflow-profile none` skips it.
# rerun-incomplete: after a crash, the rerun redoes the jobs that were cut short.
cores: 2
printshellcmds: true
rerun-incomplete: true
keep-going: false
show-failed-logs: true

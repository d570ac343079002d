# Local runs: `snakemake --workflow-profile workflow/profiles/default` (Snakemake picks this
# profile up by itself when it lies at workflow/profiles/default).
cores: 2
printshellcmds: true
rerun-incomplete: true
keep-going: false
show-failed-logs: true

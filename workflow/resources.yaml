# Cluster requests per rule (mem_mb in MB, runtime_min in minutes, for attempt 1;
# a retry asks for attempt x as much), from the Snakemake benchmark files of the
# default study. Generated, do not edit; the margins are in
# workflow/metacirc/cluster_resources.py. Regenerate after a full run with:
#   python -m metacirc.cluster_resources benchmarks/rules -o workflow/resources.yaml
# then replace tests/fixtures/benchmarks/rules by benchmarks/rules (the tests check against it)
# memory: max_rss x 1.5 + 500 MB, rounded up to 100 MB, at least 1000 MB
# runtime: s x 3.0, rounded up to minutes, at least 10 min
# jobs: the jobs (model, model/method) asking for 1.5 x less than their rule
# unmeasured: the request of a rule with no benchmark file
unmeasured: {mem_mb: 4000, runtime_min: 60}
rules:
  assess_surrogates:
    measured: {max_rss_mb: 430.76, s: 16.46}
    mem_mb: 1200
    runtime_min: 10
  filter_physiological:
    measured: {max_rss_mb: 451.32, s: 3.78}
    mem_mb: 1200
    runtime_min: 10
  fit_surrogates:
    measured: {max_rss_mb: 1262.74, s: 145.57}
    mem_mb: 2400
    runtime_min: 10
    jobs:
      pah/gp: {max_rss_mb: 720.71, s: 24.01, mem_mb: 1600, runtime_min: 10}
      pah/pce: {max_rss_mb: 457.61, s: 75.17, mem_mb: 1200, runtime_min: 10}
      perfusion/gp: {max_rss_mb: 692.82, s: 17.19, mem_mb: 1600, runtime_min: 10}
  inverse_problems:
    measured: {max_rss_mb: 1053.79, s: 56.76}
    mem_mb: 2100
    runtime_min: 10
  merge_shards:
    measured: {max_rss_mb: 272.66, s: 1.14}
    mem_mb: 1000
    runtime_min: 10
  morris_screening:
    measured: {max_rss_mb: 365.24, s: 17.34}
    mem_mb: 1100
    runtime_min: 10
  patient_uq:
    measured: {max_rss_mb: 1112.54, s: 123.55}
    mem_mb: 2200
    runtime_min: 10
  plot_signal_predictions:
    measured: {max_rss_mb: 352.5, s: 3.96}
    mem_mb: 1100
    runtime_min: 10
  sample_design:
    measured: {max_rss_mb: 316.1, s: 1.99}
    mem_mb: 1000
    runtime_min: 10
  scatter_design:
    measured: {max_rss_mb: 203.69, s: 0.68}
    mem_mb: 1000
    runtime_min: 10
  sensitivity_analysis:
    measured: {max_rss_mb: 1414.35, s: 73.37}
    mem_mb: 2700
    runtime_min: 10
  simulate_shard:
    measured: {max_rss_mb: 431.01, s: 58.86}
    mem_mb: 1200
    runtime_min: 10
  split_dataset:
    measured: {max_rss_mb: 294.96, s: 1.02}
    mem_mb: 1000
    runtime_min: 10

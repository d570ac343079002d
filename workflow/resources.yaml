# Cluster requests per rule (mem_mb in MB, runtime_min in minutes, for attempt 1;
# a retry asks for attempt x as much), from the Snakemake benchmark files of the
# default study. Generated, do not edit; the margins are in
# workflow/metacirc/cluster_resources.py. Regenerate after a full run with:
#   python -m metacirc.cluster_resources benchmarks/rules -o workflow/resources.yaml
# memory: max_rss x 1.5 + 500 MB, rounded up to 100 MB, at least 1000 MB
# runtime: s x 3.0, rounded up to minutes, at least 10 min
# jobs: the jobs (model, model/method) asking for 1.5 x less than their rule
# unmeasured: the request of a rule with no benchmark file
unmeasured: {mem_mb: 4000, runtime_min: 60}
rules:
  assess_surrogates:
    measured: {max_rss_mb: 432.82, s: 23.05}
    mem_mb: 1200
    runtime_min: 10
  filter_physiological:
    measured: {max_rss_mb: 558.0, s: 4.33}
    mem_mb: 1400
    runtime_min: 10
  fit_surrogates:
    measured: {max_rss_mb: 1553.23, s: 279.35}
    mem_mb: 2900
    runtime_min: 14
    jobs:
      liver/gp: {max_rss_mb: 754.42, s: 63.97, mem_mb: 1700, runtime_min: 10}
      pah/gp: {max_rss_mb: 663.54, s: 26.8, mem_mb: 1500, runtime_min: 10}
      pah/pce: {max_rss_mb: 818.75, s: 71.31, mem_mb: 1800, runtime_min: 10}
      perfusion/gp: {max_rss_mb: 686.7, s: 20.55, mem_mb: 1600, runtime_min: 10}
      perfusion/pce: {max_rss_mb: 565.62, s: 32.45, mem_mb: 1400, runtime_min: 10}
  inverse_problems:
    measured: {max_rss_mb: 1066.6, s: 89.38}
    mem_mb: 2100
    runtime_min: 10
  merge_shards:
    measured: {max_rss_mb: 401.72, s: 1.51}
    mem_mb: 1200
    runtime_min: 10
  morris_screening:
    measured: {max_rss_mb: 458.86, s: 16.57}
    mem_mb: 1200
    runtime_min: 10
  patient_uq:
    measured: {max_rss_mb: 1120.76, s: 256.63}
    mem_mb: 2200
    runtime_min: 13
  plot_signal_predictions:
    measured: {max_rss_mb: 356.63, s: 4.12}
    mem_mb: 1100
    runtime_min: 10
  sample_design:
    measured: {max_rss_mb: 467.6, s: 20.24}
    mem_mb: 1300
    runtime_min: 10
  scatter_design:
    measured: {max_rss_mb: 248.51, s: 1.8}
    mem_mb: 1000
    runtime_min: 10
  sensitivity_analysis:
    measured: {max_rss_mb: 1406.64, s: 77.65}
    mem_mb: 2700
    runtime_min: 10
  simulate_shard:
    measured: {max_rss_mb: 433.67, s: 51.71}
    mem_mb: 1200
    runtime_min: 10
  split_dataset:
    measured: {max_rss_mb: 435.33, s: 2.81}
    mem_mb: 1200
    runtime_min: 10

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
  assess_coverage:
    measured: {max_rss_mb: 1105.66, s: 10.7}
    mem_mb: 2200
    runtime_min: 10
    jobs:
      perfusion: {max_rss_mb: 573.7, s: 5.52, mem_mb: 1400, runtime_min: 10}
  assess_surrogates:
    measured: {max_rss_mb: 511.2, s: 17.95}
    mem_mb: 1300
    runtime_min: 10
  clinical_inverse:
    measured: {max_rss_mb: 1244.82, s: 48.06}
    mem_mb: 2400
    runtime_min: 10
  ensemble_sensitivity:
    measured: {max_rss_mb: 1360.33, s: 140.0}
    mem_mb: 2600
    runtime_min: 10
  filter_physiological:
    measured: {max_rss_mb: 551.11, s: 4.19}
    mem_mb: 1400
    runtime_min: 10
  fit_surrogates:
    measured: {max_rss_mb: 1549.52, s: 242.56}
    mem_mb: 2900
    runtime_min: 13
    jobs:
      liver/gp: {max_rss_mb: 861.9, s: 58.91, mem_mb: 1800, runtime_min: 10}
      pah/gp: {max_rss_mb: 745.7, s: 26.9, mem_mb: 1700, runtime_min: 10}
      pah/pce: {max_rss_mb: 880.2, s: 95.8, mem_mb: 1900, runtime_min: 10}
      perfusion/gp: {max_rss_mb: 697.62, s: 17.73, mem_mb: 1600, runtime_min: 10}
      perfusion/pce: {max_rss_mb: 586.75, s: 33.67, mem_mb: 1400, runtime_min: 10}
  identifiability:
    measured: {max_rss_mb: 1214.75, s: 32.41}
    mem_mb: 2400
    runtime_min: 10
  inverse_problems:
    measured: {max_rss_mb: 1269.32, s: 72.03}
    mem_mb: 2500
    runtime_min: 10
  merge_shards:
    measured: {max_rss_mb: 401.7, s: 1.43}
    mem_mb: 1200
    runtime_min: 10
  morris_screening:
    measured: {max_rss_mb: 419.92, s: 36.69}
    mem_mb: 1200
    runtime_min: 10
  patient_posterior:
    measured: {max_rss_mb: 1403.93, s: 106.54}
    mem_mb: 2700
    runtime_min: 10
  patient_uq:
    measured: {max_rss_mb: 1306.47, s: 167.97}
    mem_mb: 2500
    runtime_min: 10
  plot_signal_predictions:
    measured: {max_rss_mb: 447.59, s: 4.51}
    mem_mb: 1200
    runtime_min: 10
  sample_design:
    measured: {max_rss_mb: 428.5, s: 22.23}
    mem_mb: 1200
    runtime_min: 10
  scatter_design:
    measured: {max_rss_mb: 302.79, s: 1.08}
    mem_mb: 1000
    runtime_min: 10
  sensitivity_analysis:
    measured: {max_rss_mb: 1652.41, s: 79.2}
    mem_mb: 3000
    runtime_min: 10
  simulate_shard:
    measured: {max_rss_mb: 509.86, s: 68.14}
    mem_mb: 1300
    runtime_min: 10
  split_dataset:
    measured: {max_rss_mb: 446.71, s: 1.35}
    mem_mb: 1200
    runtime_min: 10

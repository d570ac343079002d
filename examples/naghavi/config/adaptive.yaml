# An adaptive study of the Naghavi example (examples/naghavi/README.md, "An adaptive study"):
# 512 runs chosen in waves instead of the 2,176 of the Saltelli design, scored on an
# independent test set of 512 scrambled-Sobol' runs of a seed of their own.
#
# Read on top of config/config.yaml (Snakemake merges a --configfile into the config file
# key by key), from the repository root:
#   snakemake --directory examples/naghavi --configfile examples/naghavi/config/adaptive.yaml
# (or: make run ARGS="--directory examples/naghavi --configfile examples/naghavi/config/adaptive.yaml";
# the --configfile path is relative to where snakemake starts, not to --directory).
# The entry has a key of its own, so its results go to results/naghavi_adaptive/ beside
# the Saltelli study's results/naghavi/, and the Saltelli entry is switched off here. Its
# environment is built once more for this key (about 40-80 s).
#
# 1,024 0D runs in all, about 1.1 s of CPU each: 512 design runs (wave 0: 128 Sobol' runs;
# then 6 waves of 64) and 512 test runs. benchmarks/bench_designs_naghavi.py runs this very
# design (its replicate 0) and test set beside scrambled-Sobol' designs of up to 1,024 runs.

models:
  naghavi:
    enabled: false
  naghavi_adaptive:
    space_file: naghavi.yaml
    methods: [nn, gp]
    design:
      scheme: adaptive
      initial: 128      # wave 0: 8 runs per input, a scrambled Sobol' design
      batch: 64         # 6 more waves; each costs one proposal (GP fits, about a minute)
      budget: 512       # every run counts, failed ones included
      candidates: 4096
    test_design:
      scheme: sobol
      runs: 512
    simulator:
      command: ["{python}", "naghavi_run.py", "{inputs}", "{outputs}"]
      format: csv
      chunk_size: 32    # rows per program call: a wave of 64 is 2 calls side by side
      timeout_s: 900
      environment:
        requirements: requirements.txt
        python: python3

split:
  training_sizes: [128, 256, 400]   # 80 % of the 512 design runs are the training set

surrogates:
  methods: [nn, gp]

sensitivity:
  bar_outputs: {naghavi_adaptive: lv_pressure_max}

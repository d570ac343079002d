# Example study: ModularCirc's Naghavi model, an external program in its own pinned virtual
# environment (examples/naghavi/README.md). Not part of the default study.
# From the repository root:
#   make run ARGS="--directory examples/naghavi"
# (or, in the environment: snakemake --directory examples/naghavi); results, logs and
# benchmarks land under examples/naghavi/. Paths below are relative to that folder.
# 16 sampled inputs, (2d+2)N = 34 x 64 = 2,176 runs of about 1.1 s of CPU each across the
# ranges (0.8 s at the defaults): about 20 min on 2 free cores; the 80 % training set (1,740 runs)
# reaches N = 1,024, the size of
# AutoEmulate's published emulator comparison.
seed: 20241202

models:
  naghavi:
    space_file: naghavi.yaml
    base_samples: 64
    second_order: true
    methods: [nn, pce, gp]
    simulator:
      command: ["{python}", "naghavi_run.py", "{inputs}", "{outputs}"]
      format: csv
      chunk_size: 100    # rows per program call (about 2 min each), well inside timeout_s
      timeout_s: 900
      environment:       # built once by rule build_environment (about 40 s from PyPI)
        requirements: requirements.txt
        python: python3  # must be Python 3.11 or newer (contourpy 1.3.3)

simulation:
  shards: 4
  threads: 1

filter:
  train_on: converged    # as the case study: every run that converged, no range filter

split:
  test_fraction: 0.2
  training_sizes: [128, 256, 512, 1024]

surrogates:
  methods: [nn, pce, gp]

sensitivity:
  enabled: true
  nn_base_samples: 16384
  bar_outputs: {naghavi: lv_pressure_max}

inverse:
  enabled: false
uq:
  enabled: false
morris:
  enabled: false

# Example study: a model written in C, compiled by the study's first rule and run through
# the command route (examples/windkessel_c/README.md). Not part of the default study.
# From the repository root:
#   make run ARGS="--directory examples/windkessel_c"
# (or, in the environment: snakemake --directory examples/windkessel_c); results, logs and
# benchmarks land under examples/windkessel_c/. Paths below are relative to that folder.
# 7 sampled inputs, (2d+2)N = 16 x 1024 = 16,384 runs of about 4 ms each.
seed: 20241201

models:
  windkessel:
    space_file: windkessel.yaml
    base_samples: 1024
    second_order: true
    methods: [nn, pce, gp]
    simulator:
      command: ["{build}/windkessel", "{inputs}", "{outputs}"]
      format: csv
      timeout_s: 600
      build:
        # A missing compiler fails `snakemake -n`, naming it (`cc`); name another here.
        command: ["cc", "-O2", "-o", "{build}/windkessel", "windkessel.c", "-lm"]
        sources: [windkessel.c]

simulation:
  shards: 2
  threads: 1
  batch_size: 2048

split:
  test_fraction: 0.2
  training_sizes: [100, 200, 500, 1000, 2000, 5000, 10000]

surrogates:
  methods: [nn, pce, gp]

sensitivity:
  enabled: true
  nn_base_samples: 16384
  bar_outputs: {windkessel: mean_aortic_pressure}

inverse:                 # estimate the 7 sampled inputs from the 6 outputs through the NN
  enabled: true
  models: [windkessel]
  entries: {windkessel: {shown: r_peripheral}}
  test_cases: 200
  starts: 4

uq:
  enabled: false
morris:
  enabled: false

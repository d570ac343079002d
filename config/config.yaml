# A metacirc study. Every field is optional (workflow/schemas/config.schema.yaml gives the
# defaults and what each allows); `snakemake --cores 2` runs this study end to end.

seed: 20240917

# The models of the study and their own settings. Each takes its inputs, outputs, ranges
# and options from config/models/<model>.yaml unless `space_file` names another file.
models:
  perfusion:             # Model 3: contrast-agent transport, 200-sample organ signal
    base_samples: 1024   # N (a power of two); (2d+2)N = 20,480 runs with 9 inputs
  liver:                 # Model 1: portal pressure after partial hepatectomy
    base_samples: 1024   # 38,912 runs with 18 inputs
    options:
      resection: right   # right | left hepatectomy, or a fraction (see config/models/liver.yaml)
  pah:                   # Model 2: pulmonary arterial hypertension with a Potts shunt
    variant: post        # post (shunt) | pre (no shunt)
    base_samples: 1024   # 22,528 runs with 10 inputs

sampling:
  base_samples: 1024
  second_order: true     # (2d+2)N runs; false gives (d+2)N (first and total order only)

simulation:
  shards: 4              # jobs per model; --set-scatter simulate=K overrides
  threads: 1             # threads per shard
  batch_size: 2048       # samples simulated together (progress is logged per batch)

filter:
  train_on: physiological   # physiological | converged

split:
  test_fraction: 0.2
  training_sizes: [100, 200, 500, 1000, 2000, 5000, 10000, 20000]

morris:                  # Morris screening of the full Model 2 parameter set
  enabled: true
  model: pah
  variants: [post]
  trajectories: 20
  levels: 4

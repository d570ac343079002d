# A metacirc study. Every field is optional (workflow/schemas/config.schema.yaml gives the
# defaults and what each allows); `snakemake --cores 2` runs this study end to end.

seed: 20240917

# The models of the study and their own settings. Each takes its inputs, outputs, ranges
# and options from config/models/<model>.yaml unless `space_file` names another file.
models:
  perfusion:             # Model 3: contrast-agent transport, 200-sample organ signal
    base_samples: 1024   # N (a power of two); (2d+2)N = 20,480 runs with 9 inputs
    methods: [nn, nn_paper, pce, gp, lstm, nn_signal]   # all but the NN ensemble
  liver:                 # Model 1: portal pressure after partial hepatectomy
    base_samples: 1024   # 38,912 runs with 18 inputs
    options:
      resection: right   # right | left hepatectomy, or a fraction (see config/models/liver.yaml)
  pah:                   # Model 2: pulmonary arterial hypertension with a Potts shunt
    variant: post        # post (shunt) | pre (no shunt)
    base_samples: 1024   # 22,528 runs with 10 inputs
    methods: [nn, nn_paper, pce, gp]   # Model 2's NN ensemble is pah_pre's (the posterior's
                         # emulator); one more here cost 270 s of the study's 25 minutes
  pah_pre:               # Model 2 again, before the intervention (no shunt): the patient UQ's
    model: pah           # inverse problem runs on its NN
    variant: pre
    base_samples: 512    # 11,264 runs
    methods: [nn, nn_ensemble]   # the ensemble's calibrated std: the posterior's emulator error

sampling:
  base_samples: 1024
  second_order: true     # (2d+2)N runs; false gives (d+2)N (first and total order only)

simulation:
  shards: 4              # jobs per model; --set-scatter simulate=K overrides
  threads: 1             # threads per shard
  batch_size: 2048       # samples simulated together (memory; results and reruns do not depend on it)

filter:
  train_on: physiological   # physiological | converged

test_design:             # every built-in entry's independent test set: space-filling runs of
  scheme: sobol          # their own seed, never trained on; the figures and tables rest on it
  runs: 2048             # (the paper's held-out 20 % of the design rows is scored beside it)

split:
  test_fraction: 0.2
  training_sizes: [100, 200, 500, 1000, 2000, 5000, 10000, 20000]

surrogates:              # metamodels, swept over split.training_sizes
  methods: [nn, nn_paper, pce, gp, lstm, nn_signal, nn_ensemble]   # lstm, nn_signal: signal
                         # models only; nn_ensemble (5 NNs, mean and calibrated std): full size only
  threads: 1             # per fit job; two jobs run side by side with --cores 2
  settings: {}           # method -> overrides, e.g. {gp: {max_train: 2000}}

sensitivity:             # Sobol' indices: 0D design, NN (larger design), PCE coefficients
  nn_base_samples: 16384
  bar_outputs: {liver: portal_pressure, pah: qp_qs_ratio, pah_pre: mean_pa_pressure,
                perfusion: peak_time}   # the output of each entry's bar chart

inverse:                 # parameter estimation through the NN (LSTM for the signal model)
  models: [pah, perfusion]
  test_cases: 200
  starts: 4

uq:                      # two-step UQ of the PAH patient (paper, Table patdata)
  pre_model: pah_pre
  post_model: pah
  samples: 2048
  reference_problems: 64 # also solved directly on the 0D model

morris:                  # Morris screening of the full Model 2 parameter set
  enabled: true
  model: pah
  variants: [post]
  trajectories: 20
  levels: 4

# history_matching:      # on by default with uq: the PAH patient (uq.pre_model, uq.measurements),
#   entry: my_model      # results/pah/history_matching/. Name another entry, a user model's
#   measurements:        # included, with its own measured outputs (and fixed_inputs) to match
#     mean_aortic_pressure: {value: 96.0, relative_error: 0.03}   # it instead:
#                        # results/<entry>/history_matching/ (README, "History matching")

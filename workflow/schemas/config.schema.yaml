$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  Configuration of a metacirc study (config/config.yaml). Every field has a default, so an
  empty file is a valid study; see the README for what each stage makes.
type: object
additionalProperties: false
properties:
  seed:
    type: integer
    minimum: 0
    default: 20240917
    description: Master seed; every stage derives its own seed from it and a stage label.
  models:
    type: object
    description: >
      The models of the study, by name, each with its own settings (base_samples and
      second_order default to those of `sampling`). An entry runs a built-in model (its
      key or `model:` names one of the catalog, workflow/metacirc/models/catalog.py) or,
      with a `simulator:` block, a user model: the entry's own simulator on the inputs and
      outputs of its `space_file` (required; its key must not be a built-in model's name).
    propertyNames:
      pattern: "^[a-z][a-z0-9_]*$"
    minProperties: 1
    default: {perfusion: {}}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        enabled:
          type: boolean
          default: true
        model:
          type: string
          description: >
            The built-in model of this entry (one of the catalog's, filled in at
            validation); may be left out when the key is the model's name. A study can hold
            one model twice under two keys (pah and pah_pre, say). Not with `simulator:`.
        variant:
          type: [string, "null"]
          description: >
            Model variant (pah - post or pre, the catalog's variants); null for the model's
            default. A user model has only `default`.
        space_file:
          type: [string, "null"]
          description: >
            Parameter-space file, relative to the working directory; default
            config/models/<model>.yaml. For a built-in model it must have the inputs and
            outputs of the shipped file (each output the same kind, signal or scalar).
        options:
          type: object
          description: >
            Overrides of the `options` of the parameter-space file, merged key by key at
            every level (`{solver: {max_cycles: 80}}` keeps the other solver settings);
            the keys and their defaults are those of config/models/<model>.yaml. An unknown
            key or a value the model cannot run with fails `snakemake -n`, naming it.
        base_samples:
          $ref: "#/$defs/base_samples"
        second_order:
          type: boolean
        design:
          $ref: "#/$defs/design"
        test_design:
          description: >
            This entry's independent test set: a design of its own (`scheme`, `runs`),
            simulated and filtered like the design, scored by every metamodel and never
            trained on; false for none. Default: `test_design` for a built-in model, none
            for a user model (its runs cost real time: give the block to get one).
          oneOf:
            - $ref: "#/$defs/test_design"
            - const: false
        methods:
          type: array
          uniqueItems: true
          items:
            type: string  # one of the registered methods (metacirc.study.schema.study_schema)
          description: This entry's metamodel methods; default surrogates.methods.
        filter_ranges:
          type: object
          description: "Overrides of output ranges, output name -> [low, high] (null for an open end)."
          additionalProperties:
            type: array
            minItems: 2
            maxItems: 2
            items:
              type: [number, "null"]
        simulator:
          type: object
          additionalProperties: false
          description: >
            Makes the entry a user model run by its own simulator: exactly one of
            `callable` (a Python function, or a Model subclass) and `command` (a program
            that reads the input table {inputs} and writes the output table {outputs}).
            Checked at `snakemake -n`, naming the field.
          properties:
            callable:
              type: string
              description: >
                "path/to/file.py:function" or "package.module:function" (paths relative to
                the working directory).
            batched:
              type: boolean
              description: >
                Callable only. true (default): a DataFrame of inputs -> a DataFrame of
                outputs (optional status, reason); false: dict input -> float to dict
                output -> float (a list for a signal), one sample per call.
            command:
              type: array
              minItems: 1
              items:
                type: string
              description: >
                The program and its arguments; placeholders {inputs}, {outputs}, {build},
                {python}, {workdir}.
            format:
              enum: [csv, parquet]
              description: Command only. Format of the {inputs} and {outputs} tables (default csv).
            timeout_s:
              type: number
              exclusiveMinimum: 0
              description: Command only. Seconds one program call may take (default 600).
            chunk_size:
              type: integer
              minimum: 0
              description: Command only. Rows per program call; 0 (default) the whole shard in one call.
            build:
              type: object
              additionalProperties: false
              required: [command]
              description: Compile the program once (rule build_simulator) before any simulation.
              properties:
                command:
                  type: array
                  minItems: 1
                  items:
                    type: string
                  description: The build command; placeholders as in `command`.
                sources:
                  type: array
                  items:
                    type: string
                  description: Files whose change rebuilds the program.
            environment:
              type: object
              additionalProperties: false
              required: [requirements]
              description: The simulator's own virtual environment (rule build_environment).
              properties:
                requirements:
                  type: string
                  description: Its pip requirements (or lock) file.
                python:
                  type: string
                  description: Interpreter that creates the environment (default python3).
            threads:
              type: integer
              minimum: 1
              description: Threads of each of the entry's simulation shards (default simulation.threads).
            mem_mb:
              type: integer
              minimum: 1
              description: Memory of each of the entry's simulation shards, MB.
            runtime_min:
              type: integer
              minimum: 1
              description: Wall time of each of the entry's simulation shards, minutes.
  test_design:
    type: object
    additionalProperties: false
    default: {}
    description: >
      The independent test set of every built-in entry (an entry's own `test_design`
      replaces it, key by key; false for none): `runs` points of their own design and
      seed, simulated and filtered like the study's design, on which every metamodel is
      scored and never trained. The paper's protocol (a random `split.test_fraction` of the
      design's rows) is scored beside it (assessment/metrics_design_rows.csv). Its runs are
      the assessment's cost, reported apart from the design's.
    properties:
      scheme:
        enum: [sobol, lhs]
        default: sobol
        description: The test set's space-filling scheme (see `models.<entry>.design`).
      runs:
        type: [integer, "null"]
        minimum: 2
        default: null
        description: >
          0D runs of the test set (before the physiological filter); null: as many as the
          paper's protocol holds out (split.test_fraction x the design's runs), at least 64.
  sampling:
    type: object
    additionalProperties: false
    default: {}
    properties:
      base_samples:
        $ref: "#/$defs/base_samples"
        default: 1024
      second_order:
        type: boolean
        default: true
        description: "Saltelli design with second-order terms: N_s = (2d+2)N; else (d+2)N."
  simulation:
    type: object
    additionalProperties: false
    default: {}
    properties:
      shards:
        type: integer
        minimum: 1
        maximum: 4096
        default: 4
        description: Number of simulation shards (jobs) per model; `--set-scatter simulate=K` overrides it.
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 1
        description: Threads per simulation shard.
      batch_size:
        type: integer
        minimum: 1
        default: 2048
        description: >
          The one batching knob: samples simulated together, in every simulation shard and
          Morris screening job (the models do not split a batch further; the 0D runs of the
          inverse and UQ stages, 200 to 2048 samples, run as one batch). It bounds memory
          (peak growth measured at about 50 kB per sample for Models 2 and 3, 85 kB for
          Model 1: 100 to 170 MB at 2048) and sets how often progress is logged. A performance setting only: results are the same bit for bit
          whatever its value, and changing it reruns no job.
      mem_mb:
        type: integer
        minimum: 100
        description: >
          Memory of each simulation shard job in MB (first attempt; a retry asks for attempt x
          as much). Unset: the default study's measured request in workflow/resources.yaml.
      runtime_min:
        type: integer
        minimum: 1
        description: >
          Wall time of each simulation shard job in minutes (first attempt, grows with the
          attempt). Unset: the measured request in workflow/resources.yaml.
  filter:
    type: object
    additionalProperties: false
    default: {}
    properties:
      train_on:
        enum: [physiological, converged]
        default: physiological
        description: >
          Train (and test) on samples inside every physiological range, or on every
          converged sample (and filter after prediction).
  split:
    type: object
    additionalProperties: false
    default: {}
    properties:
      test_fraction:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.2
      training_sizes:
        type: array
        items:
          type: integer
          minimum: 10
        minItems: 1
        uniqueItems: true
        default: [100, 200, 500, 1000, 2000, 5000, 10000, 20000]
        description: Nested training-set sizes for the sweep; sizes above the training set are clipped.
  surrogates:
    type: object
    additionalProperties: false
    default: {}
    description: >
      The metamodels and their training-size sweep (one job per model and method, fitting
      every size of split/training_sizes.json).
    properties:
      enabled:
        type: boolean
        default: true
      methods:
        type: array
        uniqueItems: true
        items:
          type: string  # one of the registered methods (metacirc.study.schema.study_schema)
        default: [nn, nn_paper, pce, gp, lstm, nn_signal]
        description: >
          Methods to sweep. nn, nn_paper, pce, gp and nn_ensemble (five NNs: mean and a
          calibrated spread, fitted at the full training size only) predict a model's scalar outputs;
          lstm and nn_signal predict its signal (Model 3's concentration) and apply only to
          models that have one.
      settings:
        type: object
        default: {}
        propertyNames:
          type: string  # one of the registered methods (metacirc.study.schema.study_schema)
        additionalProperties:
          type: object
        description: >
          Overrides of a method's settings, method -> {setting: value}. Every setting's
          type, allowed range and default are those of its method's entry in
          workflow/metacirc/surrogates/registry.py (listed in config/README.md); a wrong
          name, type or value fails `snakemake -n`, every problem named at once.
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 1
        description: >
          Threads of each fit job (TensorFlow, OpenTURNS, BLAS). Results depend on it
          (floating-point reductions), not on --cores.
      mem_mb:
        type: integer
        minimum: 100
        description: >
          Memory of each metamodel fit job in MB (first attempt; a retry asks for attempt x
          as much). Unset: the default study's measured request in workflow/resources.yaml.
      runtime_min:
        type: integer
        minimum: 1
        description: >
          Wall time of each metamodel fit job in minutes (first attempt, grows with the
          attempt). Unset: the measured request in workflow/resources.yaml.
  sensitivity:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Sobol' indices of every output three ways: straight from the simulated Saltelli
      design (0d), on the full-size NN with a larger design (nn), and from the full-size
      PCE's coefficients (pce).
    properties:
      enabled:
        type: boolean
        default: true
      nn_base_samples:
        $ref: "#/$defs/base_samples"
        default: 16384
        description: N of the Saltelli design evaluated on the NN ((d+2)N predictions).
      bootstrap_resamples:
        type: integer
        minimum: 10
        default: 100
      conf_level:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.95
      bar_outputs:
        type: object
        default: {}
        additionalProperties:
          type: string
        description: >
          Study entry -> the scalar output of its bar chart (default its first output). An
          output the entry does not have fails `snakemake -n`, naming it; a key that is no
          study entry is ignored with a warning.
  inverse:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Parameter estimation through the full-size NN (LSTM for a signal) by Adam on
      sigmoid-mapped parameters, many problems and random starts in one batch; checked on
      test-set samples and re-simulated on the 0D model.
    properties:
      enabled:
        type: boolean
        default: true
      models:
        type: array
        items:
          type: string
        default: [pah, perfusion]
        description: >
          Study entries whose synthetic inverse check runs. An entry that is not an enabled
          study entry, or sweeps no metamodel the check can use (nn; lstm or nn_signal for
          a model with a signal output), is skipped with a warning at `snakemake -n`.
      entries:
        type: object
        default: {perfusion: {shown: stenosis_area_reduction}}
        propertyNames:
          pattern: "^[a-z][a-z0-9_]*$"
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            estimate:
              type: array
              minItems: 1
              uniqueItems: true
              items:
                type: string
              description: >
                The sampled inputs estimated; default every sampled input not in `fixed`.
                An input not estimated is held at each test sample's own value (known, as
                if measured) unless `fixed` gives it a value.
            fixed:
              type: object
              additionalProperties:
                type: number
              description: >
                Sampled inputs held at a given value (input name -> value in its unit,
                inside its bounds) instead of being estimated.
            shown:
              type: string
              description: >
                The estimated input of the recovered-against-true figure; default the one
                recovered best (lowest mean error).
        description: >
          Study entry -> what its inverse check estimates, holds and shows. Default:
          Model 3's figure shows the stenosis area reduction, every sampled input of every
          entry is estimated. Unknown inputs, values outside their bounds and a shown
          input that is not estimated fail `snakemake -n`, naming the field.
      test_cases:
        type: integer
        minimum: 1
        default: 200
        description: >
          Test samples solved per entry (the first ones of its test set); more than its
          test set holds is clipped, with a warning at `snakemake -n` when it exceeds the
          entry's runs x split.test_fraction and a line in the job's log.
      starts:
        type: integer
        minimum: 1
        default: 4
      iterations:
        type: integer
        minimum: 1
        default: 2000
      learning_rate:
        type: number
        exclusiveMinimum: 0
        default: 0.05
      tolerance:
        type: number
        minimum: 0
        default: 1.0e-6
        description: Stop when every problem's best misfit changed by less than this (relative) over `patience` iterations.
      patience:
        type: integer
        minimum: 1
        default: 100
  uq:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Two-step UQ of the PAH patient: inverse UQ of the measurements through the NN of the
      pre-intervention entry, forward UQ with the shunt through the post-intervention NN
      and the 0D model.
    properties:
      enabled:
        type: boolean
        default: true
      pre_model:
        type: string
        default: pah_pre
        description: >
          Study entry of the pre-intervention model: model pah, variant pre (no shunt), with
          a differentiable metamodel of its scalar outputs (nn, else nn_paper) among its
          methods.
      post_model:
        type: string
        default: pah
        description: >
          Study entry of the post-intervention model: model pah, variant post (shunt), with
          a differentiable metamodel of its scalar outputs (nn, else nn_paper).
      samples:
        type: integer
        minimum: 2
        default: 2048
      measurements:
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          required: [value, relative_error]
          properties:
            value:
              type: number
            relative_error:
              type: number
              minimum: 0
              exclusiveMaximum: 1
        default:
          aortic_diastolic_pressure: {value: 53, relative_error: 0.025}
          mean_aortic_pressure: {value: 69, relative_error: 0.025}
          aortic_systolic_pressure: {value: 94, relative_error: 0.025}
          pa_diastolic_pressure: {value: 67, relative_error: 0.025}
          mean_pa_pressure: {value: 85, relative_error: 0.025}
          pa_systolic_pressure: {value: 112, relative_error: 0.025}
          lv_stroke_volume: {value: 51, relative_error: 0.08}
          rv_stroke_volume: {value: 51, relative_error: 0.08}
        description: >
          The patient's measurements (scalar outputs of the pre-intervention entry) and
          their uniform relative errors (paper, Table patdata).
      fixed_inputs:
        type: object
        additionalProperties:
          type: number
        default: {shunt_diameter: 7.6, shunt_loss_coefficient: 3.0}
        description: >
          Inputs held fixed in the inverse UQ (the pre-intervention model ignores the
          shunt's geometry): sampled inputs of the pre-intervention entry, each value inside
          its bounds; at least one sampled input must be left to estimate.
      intervention:
        type: object
        additionalProperties:
          type: number
        default: {shunt_diameter: 10.0, shunt_loss_coefficient: 3.0}
        description: >
          Inputs set for the forward UQ (the shunt; D = 1.0 cm, k = 3.0): sampled inputs of
          the post-intervention entry, each value inside its bounds.
      reference_problems:
        type: [integer, string]
        minimum: 0
        pattern: "^all$"
        default: 64
        description: >
          Inverse problems (the first of the measurement samples) also solved directly on
          the 0D model, all together by batched bounded least squares, to check the NN's:
          a number from 0 to uq.samples, or all (the default study's 2048: 43 0D runs per
          problem, 20-26 minutes with uq.threads 2 on two cores shared with other jobs).
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 1
        description: >
          Threads of the patient UQ job (TensorFlow's, BLAS's and the 0D runs' numba
          threads). One by default: the job then runs beside the study's one-thread fits (with two it used 1.5 cores on average and waited for
          both to be free).
  morris:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled:
        type: boolean
        default: true
      model:
        type: string
        default: pah
        description: >
          The model screened: a built-in model (one of the catalog's, filled in at
          validation) or the key of a user-model entry.
      variants:
        type: array
        items:
          type: string
        minItems: 1
        default: [post]
      trajectories:
        type: integer
        minimum: 2
        default: 20
      levels:
        type: integer
        minimum: 2
        default: 4
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 2
        description: Threads of each Morris screening job.
      seed:
        type: [integer, "null"]
        default: null
        description: Seed of the Morris design; null derives one from the master seed.
  posterior:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Bayesian posterior of the PAH patient (the UQ's measurements, pre-intervention
      entry): uniform priors on the bounds of the inputs the UQ estimates, a likelihood of
      the measurement errors plus the emulator's own predictive variance, sampled by emcee
      with the log-probability of all walkers one batch through the network; R-hat and ESS
      by ArviZ; the posterior predictive of the shunt's outcomes through the
      post-intervention NN and the 0D model beside the two-step Monte Carlo of `uq`. Runs
      when `uq` is enabled.
    properties:
      enabled:
        type: boolean
        default: true
      likelihood:
        enum: [gaussian, uniform]
        default: gaussian
        description: >
          gaussian: independent normal errors whose standard deviation is the half-width
          (relative error x value) of each measurement of `uq.measurements`, widened in
          quadrature by the emulator's predictive sd; uniform: the paper's box (the
          half-widths, widened the same way), flat inside.
      emulator_variance:
        type: boolean
        default: true
        description: >
          Add the predictive variance of the pre-intervention entry's nn_ensemble (where the
          entry sweeps it) to the likelihood's; without an ensemble the single NN is used
          with zero emulator variance.
      walkers:
        type: integer
        minimum: 4
        default: 64
        description: >
          emcee walkers (at least twice the estimated inputs); each half is one batch
          through the network. Fewer walkers do not shorten the chain R-hat needs (32 or 48
          reach no lower R-hat at equal steps) and give less ESS.
      steps:
        type: integer
        minimum: 10
        default: 30000
        description: >
          Steps of every walker. R-hat − 1 is about tau / kept steps, whatever the walkers:
          on the default study the slowest inputs (ventricular stress, RV wall volume, tau
          about 150 steps) reached R-hat 1.0100 at 16,000 steps and 1.0049–1.0060 at 24,000
          (by seed); at 30,000, 1.0049–1.0053 over three seeds (bulk ESS at least 12,000),
          about 1 min of sampler on 2 cores with the NumPy forward pass of the network.
      burn_in:
        type: integer
        minimum: 0
        default: 1000
        description: Steps dropped at the start of every walker (less than `steps`).
      start:
        enum: [two_step, map]
        default: two_step
        description: >
          Where the walkers start: two_step, at random estimates of the two-step Monte
          Carlo (close to the posterior already, so the burn-in is short); map, in a small
          ball around the maximum a posteriori estimate.
      moves:
        enum: [de, stretch]
        default: de
        description: >
          emcee's proposals: de (80 % differential evolution, 20 % DE snooker; shorter
          autocorrelation on the curved ridges of this posterior) or stretch (emcee's
          default).
      thin:
        type: integer
        minimum: 1
        default: 25
        description: >
          Keep every thin-th step of the kept chain as a draw (the default keeps about
          74,000 draws of 64 walkers x 29,000 kept steps).
      predictive_draws:
        type: integer
        minimum: 2
        default: 256
        description: Posterior draws (evenly spaced over the thinned draws) run on the post-intervention NN and the 0D model.
      r_hat_max:
        type: number
        exclusiveMinimum: 1
        default: 1.01
      ess_min:
        type: number
        minimum: 1
        default: 400
        description: A parameter counts as converged with R-hat <= r_hat_max and bulk ESS >= ess_min.
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 1
        description: >
          Threads of the posterior job (the sampler is one thread: the NumPy forward on
          batches of 32 walkers gains nothing from more).
  history_matching:
    type: object
    additionalProperties: false
    default: {}
    description: >
      History matching of a study entry to its measurements: waves of 0D runs, each after
      the first drawn inside the space not ruled out yet (NROY) by the implausibility
      I = |z - E[f(x)]| / sqrt(sd_obs^2 + sd_emu^2 + sd_disc^2) of a GP emulator per
      measured output; then the posterior (emcee) on the last wave's emulator and its
      predictive on the 0D model. A few hundred 0D runs in all
      (workflow/metacirc/analysis/history_matching.py). By default the PAH patient (the
      UQ's measurements, pre-intervention entry; runs when `uq` is enabled): the predictive
      is the shunt's, beside the full-design posterior, under results/<uq.post_model>/.
      With `entry` another entry, a user model's included: the predictive of its matched
      outputs, under results/<entry>/history_matching/.
    properties:
      enabled:
        type: boolean
        default: true
      entry:
        type: string
        description: >
          The study entry matched (an enabled entry of `models`, a user model's included);
          default uq.pre_model, the PAH patient. With an entry other than uq.pre_model,
          `measurements` is required and the stage runs whether or not `uq` is enabled.
      measurements:
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          required: [value, relative_error]
          properties:
            value:
              type: number
              description: The measured value, in the output's unit (not 0).
            relative_error:
              type: number
              exclusiveMinimum: 0
              exclusiveMaximum: 1
              description: >
                Half-width of the measurement's uniform error relative to |value|
                (sd_obs = observation_sd_scale x relative_error x |value|).
        description: >
          The measured scalar outputs of `entry`, output -> {value, relative_error}, in the
          style of uq.measurements; default uq.measurements on uq.pre_model.
      fixed_inputs:
        type: object
        additionalProperties:
          type: number
        description: >
          Sampled inputs of `entry` held at a value inside their bounds (the others are
          estimated); default uq.fixed_inputs on uq.pre_model, none elsewhere.
      initial_runs:
        type: integer
        minimum: 2
        default: 200
        description: Runs of wave 0, a scrambled Sobol' design over the prior box.
      runs_per_wave:
        type: integer
        minimum: 1
        default: 200
        description: Runs of each later wave, drawn inside NROY and spread out.
      max_waves:
        type: integer
        minimum: 1
        default: 5
        description: Waves at most, wave 0 included.
      threshold:
        description: Implausibility cut-off, or one per wave from wave 1 on (the last repeated).
        default: 3.0
        oneOf:
          - type: number
            exclusiveMinimum: 0
          - type: array
            minItems: 1
            items:
              type: number
              exclusiveMinimum: 0
      rule:
        description: >
          Which implausibility of a point must be below the threshold: max (every output),
          second_max or third_max; or one per wave from wave 1 on (the last repeated).
          Default: the second-largest in wave 1, the largest from wave 2 on.
        default: [second_max, max]
        oneOf:
          - enum: [max, second_max, third_max]
          - type: array
            minItems: 1
            items:
              enum: [max, second_max, third_max]
      discrepancy:
        type: number
        minimum: 0
        default: 0.0
        description: Model discrepancy sd, relative to each measurement's value.
      observation_sd_scale:
        type: number
        exclusiveMinimum: 0
        default: 1.0
        description: >
          sd_obs in half-widths e|z| of the measurements' uniform errors (1: the
          posterior's likelihood sd; 0.577: the uniform error's own sd, AutoEmulate's).
      stop_ratio:
        type: number
        minimum: 0
        default: 0.1
        description: Stop once the emulator's sd inside NROY is at most this times sd_obs (0 never).
      min_shrink:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.05
        description: Stop once a wave shrinks NROY by less than this share of itself (0 never).
      pool_size:
        type: integer
        minimum: 64
        default: 65536
        description: Uniform reference points of the prior box (the NROY share is measured on them).
      candidates:
        type: integer
        minimum: 1
        default: 4096
        description: NROY points each wave is picked from (at least runs_per_wave).
      cloud_scale:
        type: number
        exclusiveMinimum: 0
        default: 0.5
        description: sd of the clouds drawn around NROY points once NROY is small, per input.
      selection:
        enum: [kmeans, maximin, random]
        default: kmeans
        description: How a wave's runs are spread over the NROY candidates.
      kernel:
        enum: [shared, per_output]
        default: shared
        description: One set of GP length scales for every output, or one per output.
      fit_points:
        type: integer
        minimum: 8
        default: 400
        description: Runs the GP hyperparameters are fitted on at most.
      posterior:
        type: object
        additionalProperties: false
        default: {}
        description: >
          The posterior on the last wave's emulator (the `posterior` section's other
          settings apply): emcee walkers, steps, burn-in, thinning, and the 0D predictive
          draws.
        properties:
          walkers:
            type: integer
            minimum: 2
            default: 20
          steps:
            type: integer
            minimum: 2
            default: 25000
          burn_in:
            type: integer
            minimum: 0
            default: 1000
          thin:
            type: integer
            minimum: 1
            default: 20
          predictive_draws:
            type: integer
            minimum: 2
            default: 512
  efficiency:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Runs against accuracy (results/<entry>/design/efficiency.csv and .png): the test-set
      lowest Q2 and worst p99 relative error of the study's NN (method nn, its
      surrogates.settings) trained on the first n 0D runs of an adaptive design, of a
      scrambled Sobol' design and of random rows of the entry's Saltelli design, for each
      of `sizes` and `seeds` replicates (median and min-max), on the entry's independent
      test set (workflow/metacirc/design_efficiency.py). Off by default: it spends its own
      0D runs (about seeds x (2 x the largest size + the Saltelli rows drawn)) and
      seeds x (3 x sizes) NN fits, in one job per entry.
    properties:
      enabled:
        type: boolean
        default: false
      models:
        type: array
        items:
          type: string
        default: []
        description: >
          Study entries compared (each needs an independent test set, `test_design`);
          empty: every enabled entry that has one.
      sizes:
        type: array
        minItems: 1
        items:
          type: integer
          minimum: 2
        default: [250, 500, 1000, 2000]
        description: 0D runs per design; the largest is the adaptive design's budget.
      seeds:
        type: integer
        minimum: 1
        default: 3
        description: Replicates (designs, row draws and NN seeds), from the master seed.
      schemes:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          enum: [saltelli, sobol, adaptive]
        default: [saltelli, sobol, adaptive]
        description: The designs compared.
      sobol_sizes:
        type: array
        items:
          type: integer
          minimum: 2
        default: []
        description: Further sizes of the Sobol' design alone (a reference beyond the others).
      initial:
        type: integer
        minimum: 2
        default: 250
        description: The adaptive design's wave 0 runs (a scrambled Sobol' design).
      batch:
        type: integer
        minimum: 1
        default: 250
        description: The adaptive design's runs per later wave.
      candidates:
        type: integer
        minimum: 1
        default: 4096
        description: Candidates scored per adaptive wave.
      success_power:
        type: number
        minimum: 0
        description: >
          The adaptive design's success weight, as an entry's design.success_power (default
          1: the probability of landing in the pool as it is; 0 none; between tempered).
      threads:
        type: integer
        minimum: 1
        default: 1
        description: >
          Threads of the job's 0D runs (a user model's samples side by side, a built-in
          model's batched solver); the NN fits and the adaptive proposals use one, so that
          the result is the same bit for bit.
  identifiability:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Which inputs the data determine: Fisher information from the network's Jacobian
      (inputs scaled to their ranges, outputs to their measurement errors) at every
      synthetic inverse case and at the patient's MAP estimate, profile likelihoods (one
      input on a grid, the others re-optimised by the batched Adam of `inverse`, all
      profiles one batch), and Model 3's clinical inverse problem.
    properties:
      enabled:
        type: boolean
        default: true
      models:
        type: array
        items:
          type: string
        default: [pah, perfusion]
        description: >
          Study entries analysed (those of `inverse.models` whose inverse check runs; others
          are skipped).
      cases:
        type: integer
        minimum: 1
        default: 200
        description: Test samples whose Fisher information is computed (the first ones, as the inverse check's).
      profile_cases:
        type: integer
        minimum: 1
        default: 6
        description: The first test samples whose every input is profiled.
      profile_points:
        type: integer
        minimum: 3
        default: 11
        description: Grid values of each profiled input, evenly spaced over its range.
      profile_starts:
        type: integer
        minimum: 1
        default: 2
      profile_iterations:
        type: integer
        minimum: 1
        default: 300
        description: Adam iterations of the profiles' re-optimisation (the stopping rule of `inverse` also applies).
      relative_error:
        type: number
        exclusiveMinimum: 0
        default: 0.05
        description: >
          Measurement error (sd as a fraction of the value) of a scalar output not in
          `uq.measurements` (those keep their relative error).
      signal_relative_error:
        type: number
        exclusiveMinimum: 0
        default: 0.02
        description: Measurement error of every sample of a signal output, as a fraction of the case's peak.
      identifiable_width:
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 50
        description: An input is identifiable when its profile's 95 % interval spans at most this % of its range (median over the profiled cases).
      clinical:
        type: object
        additionalProperties: false
        default: {}
        description: >
          Model 3's clinical inverse problem: inputs measured in the clinic (the truth with
          a uniform relative error) enter as measurements (`treatment`), the others are
          estimated from the concentration signal; the target's error by severity band
          beside the all-inputs-free inverse check, and from which severity on its profile
          likelihood identifies it.
        properties:
          enabled:
            type: boolean
            default: true
          model:
            type: string
            default: perfusion
            description: Study entry (an entry of `inverse.models` with a signal output).
          target:
            type: string
            default: stenosis_area_reduction
          held:
            type: object
            additionalProperties:
              type: number
              minimum: 0
              exclusiveMaximum: 1
            default: {heart_rate: 0.05, mean_arterial_pressure: 0.05, body_weight: 0.02,
                      cardiac_output: 0.10}
            description: >
              Clinically measured input -> relative error of its measurement (the half-width
              of a uniform relative error).
          treatment:
            enum: [prior, held]
            default: prior
            description: >
              How the measured inputs enter: `prior` estimates them, each with a Gaussian
              prior term ((x − x_measured)/σ)² in the misfit, σ = error·|x_measured|/√3 (the
              uniform error's standard deviation); `held` holds them at the measured values.
          bands:
            type: array
            minItems: 2
            items:
              type: number
            default: [0.0, 0.3, 0.6, 0.9]
            description: Edges of the severity bands of the target (ascending).
          severity_bands:
            type: array
            minItems: 2
            items:
              type: number
            default: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
            description: >
              Finer edges (ascending) of the table of the target's profile widths by
              severity (`stenosis_identifiability.csv`) and of the stated threshold: the
              lowest severity from which every band has at least 90 % of its profiled cases
              identified.
          profile_cases_per_band:
            type: integer
            minimum: 1
            default: 8
            description: The first test cases of each band of `severity_bands` whose target is profiled.
          starts:
            type: integer
            minimum: 1
            default: 2
            description: Random starts of each clinical inverse problem (the other solver settings are those of `inverse`).
$defs:
  design:
    type: object
    additionalProperties: false
    description: >
      How the entry's 0D runs are chosen. saltelli (default): SALib's Saltelli design of
      base_samples and second_order, the only one the 0D Sobol' indices are computed from;
      sobol: `runs` points of a scrambled Sobol' sequence; lhs: `runs` points of a Latin
      hypercube optimised for its centred discrepancy; adaptive: waves of runs, wave 0 a
      Sobol' design of `initial` runs, each later wave `batch` runs where a GP emulator's
      spread is largest, weighed by the chance of a converged, physiological run and kept
      apart (workflow/metacirc/adaptive.py), until `budget` runs or `target`. For any scheme
      but saltelli the 0D Sobol' stage is skipped (the metamodels' indices stand) and
      metamodels train on space-filling or chosen points instead of rows of Saltelli
      blocks; sobol and adaptive training subsets follow the design's order.
    properties:
      scheme:
        enum: [saltelli, sobol, lhs, adaptive]
        default: saltelli
      runs:
        type: integer
        minimum: 2
        description: 0D runs of a sobol or lhs design (required there; saltelli takes base_samples).
      initial:
        type: integer
        minimum: 2
        description: adaptive only (required). Runs of wave 0, a scrambled Sobol' design.
      batch:
        type: integer
        minimum: 1
        description: adaptive only (required). Runs of each later wave, chosen by the emulator.
      budget:
        type: integer
        minimum: 2
        description: >
          adaptive only (required). 0D runs in all waves, failed runs included; at least
          `initial`.
      candidates:
        type: integer
        minimum: 1
        description: adaptive only. Candidate points scored per wave (default 4096).
      target:
        type: [number, "null"]
        exclusiveMinimum: 0
        description: >
          adaptive only. Stop once the emulator's spread-estimated 99th-percentile relative
          error is at most this (null, the default: spend the budget).
      emulator_runs:
        type: integer
        minimum: 10
        description: adaptive only. The most runs each wave's GP is fitted on (default 500).
      success_power:
        type: number
        minimum: 0
        description: >
          adaptive only. A candidate's score is multiplied by its probability of landing in
          the training pool (a random forest on every run so far, failed ones counted) to
          this power: 1 (the default) the probability as it is, 0 none (the classifier left
          out), between a tempered weight that lets more runs go to the pool's edge
          (benchmarks/bench_success_weighting.py).
  test_design:
    type: object
    additionalProperties: false
    properties:
      scheme:
        enum: [sobol, lhs]
      runs:
        type: [integer, "null"]
        minimum: 2
  base_samples:
    description: Base sample size N of the Saltelli design, a power of two.
    enum: [2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192, 16384, 32768, 65536]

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
      second_order default to those of `sampling`).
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
          enum: [perfusion, liver, pah]
          description: >
            The model of this entry; may be left out when the key is the model's name. A
            study can hold one model twice under two keys (pah and pah_pre, say).
        variant:
          type: [string, "null"]
          description: Model variant (pah - post or pre); null for the model's default.
        space_file:
          type: [string, "null"]
          description: Parameter-space file; default config/models/<model>.yaml.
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
        methods:
          type: array
          uniqueItems: true
          items:
            enum: [nn, nn_paper, pce, gp, lstm, nn_signal]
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
          enum: [nn, nn_paper, pce, gp, lstm, nn_signal]
        default: [nn, nn_paper, pce, gp, lstm, nn_signal]
        description: >
          Methods to sweep. nn, nn_paper, pce and gp predict a model's scalar outputs;
          lstm and nn_signal predict its signal (Model 3's concentration) and apply only to
          models that have one.
      settings:
        type: object
        default: {}
        propertyNames:
          enum: [nn, nn_paper, pce, gp, lstm, nn_signal]
        additionalProperties:
          type: object
        description: >
          Overrides of a method's settings, method -> {setting: value}; the settings and
          their defaults are in workflow/metacirc/surrogates/registry.py.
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
        description: Study entry -> the output of its bar chart (default its first output).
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
        description: Study entries whose synthetic inverse check runs (others are skipped).
      test_cases:
        type: integer
        minimum: 1
        default: 200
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
        description: Study entry of the pre-intervention model (no shunt).
      post_model:
        type: string
        default: pah
        description: Study entry of the post-intervention model (shunt).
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
        description: The patient's measurements (outputs of the model) and their uniform relative errors (paper, Table patdata).
      fixed_inputs:
        type: object
        additionalProperties:
          type: number
        default: {shunt_diameter: 7.6, shunt_loss_coefficient: 3.0}
        description: Inputs held fixed in the inverse UQ (the pre-intervention model ignores the shunt's geometry).
      intervention:
        type: object
        additionalProperties:
          type: number
        default: {shunt_diameter: 10.0, shunt_loss_coefficient: 3.0}
        description: Inputs set for the forward UQ (the shunt; D = 1.0 cm, k = 3.0).
      reference_problems:
        type: integer
        minimum: 0
        default: 64
        description: Inverse problems also solved directly on the 0D model (scipy least_squares), to check the NN's.
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 2
  morris:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled:
        type: boolean
        default: true
      model:
        enum: [perfusion, liver, pah]
        default: pah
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
$defs:
  base_samples:
    description: Base sample size N of the Saltelli design, a power of two.
    enum: [2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192, 16384, 32768, 65536]

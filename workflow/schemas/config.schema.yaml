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
      enum: [perfusion, liver, pah]
    minProperties: 1
    default: {perfusion: {}}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        enabled:
          type: boolean
          default: true
        variant:
          type: [string, "null"]
          description: Model variant (pah - post or pre); null for the model's default.
        space_file:
          type: [string, "null"]
          description: Parameter-space file; default config/models/<model>.yaml.
        options:
          type: object
          description: Overrides of the `options` of the parameter-space file.
        base_samples:
          $ref: "#/$defs/base_samples"
        second_order:
          type: boolean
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
        description: Samples simulated together inside a shard (progress is logged per batch).
      mem_mb:
        type: integer
        minimum: 100
        default: 2000
      runtime_min:
        type: integer
        minimum: 1
        default: 60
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

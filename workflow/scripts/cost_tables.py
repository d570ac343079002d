"""Rule cost_tables: the measured cost of every task, metamodels and 0D model, beside the
paper's (Tables t:cost and t:cost_models)."""

import glob
import json

import pandas as pd
from metacirc.io import read_table, write_latex, write_table
from metacirc.rule_logging import log_to
from metacirc.stages.cost_tables import metamodel_costs, zero_d_costs, zero_d_run_seconds

log = log_to(snakemake.log[0])
params = snakemake.params.entries
inputs = snakemake.input


def json_input(name):
    return json.loads(open(inputs[name]).read()) if name in inputs.keys() else None


uq = json_input("uq")
metamodel_rows, zero_d_rows = [], []
for key, entry in params["entries"].items():
    timings = read_table(inputs[f"{key}_timings"]) if entry["metrics"] else None
    sensitivity = json_input(f"{key}_sensitivity")
    inverse = json_input(f"{key}_inverse")
    metamodel_rows.append(metamodel_costs(key, timings, sensitivity, inverse,
                                          uq if uq and uq["model"] == key else None))
    # the shards' Snakemake benchmark files: wall seconds of one-thread jobs
    shards = glob.glob(f"benchmarks/rules/simulate_shard/{key}/*.tsv")
    seconds = [float(pd.read_csv(path, sep="\t")["s"].iloc[0]) for path in shards]
    runs = int(read_table(inputs[f"{key}_status"])["count"].sum())
    reference = uq["reference"] if uq and uq["model"] == key else None
    test_runs, test_seconds = 0, 0.0
    if f"{key}_test_status" in inputs.keys():
        test_runs = int(read_table(inputs[f"{key}_test_status"])["count"].sum())
        test_seconds = sum(float(pd.read_csv(path, sep="\t")["s"].iloc[0]) for path in
                           glob.glob(f"benchmarks/rules/simulate_test_shard/{key}/*.tsv"))
    zero_d_rows.append(zero_d_costs(key, entry["model"], zero_d_run_seconds(seconds, runs), runs,
                                    sum(seconds), reference, uq, entry["estimated_inputs"],
                                    test_runs, test_seconds, entry["scheme"]))
cost = pd.concat(metamodel_rows, ignore_index=True)
cost_models = pd.concat(zero_d_rows, ignore_index=True)
log.info("metamodel costs:\n%s\n0D costs:\n%s", cost.to_string(), cost_models.to_string())
write_table(cost, snakemake.output.cost)
write_latex(cost, snakemake.output.cost_tex, float_format="%.3g",
            caption="Measured cost of the metamodel tasks (seconds) and the paper's Table t:cost")
write_table(cost_models, snakemake.output.cost_models)
write_latex(cost_models, snakemake.output.cost_models_tex, float_format="%.3g",
            caption="Measured or extrapolated cost of the tasks on the 0D model (seconds), the "
                    "paper's Table t:cost_models and the ratio")

"""The toy model (toy.yaml) as an external program: ``program.py MODE INPUTS OUTPUTS``.

MODE ``ok`` computes every row; ``fail`` exits 2 after writing to stderr; ``hang`` sleeps;
``garbage`` writes bytes that are no table; ``nothing`` writes no file; ``half`` writes only
the rows of even sample_id (with sample_id); ``shuffled`` writes every row in reverse order
with sample_id; ``crashable`` exits 3 when any input a of its call exceeds 0.5, else as
``ok``. Reads and writes CSV, or Parquet where the file names end in .parquet.
"""

import sys
import time

import pandas as pd


def read(path):
    return pd.read_parquet(path) if path.endswith(".parquet") else pd.read_csv(path)


def write(table, path):
    if path.endswith(".parquet"):
        table.to_parquet(path, index=False)
    else:
        table.to_csv(path, index=False, float_format="%.17g")


def main(mode, inputs_path, outputs_path):
    print(f"program.py {mode}: starting", file=sys.stderr)
    if mode == "fail":
        print("error: the solver diverged at t=0.3 s", file=sys.stderr)
        return 2
    if mode == "hang":
        time.sleep(60)
        return 0
    if mode == "nothing":
        return 0
    if mode == "garbage":
        with open(outputs_path, "wb") as out:
            out.write(b"\x00\x01\x02 not a table \xff\n\"unterminated")
        return 0
    inputs = read(inputs_path)
    if mode == "crashable" and (inputs["a"] > 0.5).any():
        print("error: a > 0.5 in this chunk", file=sys.stderr)
        return 3
    a, b, c = inputs["a"], inputs["b"], inputs["c"]
    table = pd.DataFrame({"sample_id": inputs["sample_id"], "y": a + b * c, "z": a * b,
                          "s_0": a, "s_1": b, "s_2": c})
    if mode == "half":
        table = table[table["sample_id"] % 2 == 0]
    if mode == "shuffled":
        table = table.iloc[::-1]
    write(table, outputs_path)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))

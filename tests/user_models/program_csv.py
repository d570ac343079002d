"""The toy model (toy.yaml) as a program of the standard library alone (it runs in a bare
virtual environment): ``program_csv.py INPUTS.csv OUTPUTS.csv``."""

import csv
import sys


def main(inputs_path: str, outputs_path: str) -> int:
    with open(inputs_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    with open(outputs_path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["sample_id", "y", "z", "s_0", "s_1", "s_2"])
        for row in rows:
            a, b, c = (float(row[name]) for name in ("a", "b", "c"))
            writer.writerow([row["sample_id"], repr(a + b * c), repr(a * b), repr(a), repr(b),
                             repr(c)])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))

"""Rule split_dataset: the seeded train/test split and nested training subsets of a model,
and its test set: the independent one where the entry has it, else the held-out rows."""

from metacirc.io import read_table, write_json, write_table
from metacirc.rule_logging import log_to
from metacirc.splitting import independent_test_rows, train_test_split, training_sizes

log = log_to(snakemake.log[0])
dataset = read_table(snakemake.input.dataset)
train_on = snakemake.params.train_on
split = train_test_split(dataset, snakemake.params.test_fraction, snakemake.params.seed, train_on,
                         snakemake.params.ordered)
sizes = training_sizes(split, snakemake.params.training_sizes)
rows = dataset.set_index("sample_id")
write_table(split, snakemake.output.split)
subsets = {}
for subset, target in (("train", snakemake.output.train),
                       ("test", snakemake.output.design_test)):
    ids = split.loc[split.subset == subset].sort_values("train_rank")["sample_id"]
    subsets[subset] = rows.loc[ids].reset_index()
    write_table(subsets[subset], target)
if snakemake.input.test_dataset:
    test = independent_test_rows(read_table(snakemake.input.test_dataset), train_on)
    test_set = "independent"
else:
    test, test_set = subsets["test"], "design_rows"
write_table(test, snakemake.output.test)
log.info("%d train, %d held-out design rows; test set %s (%d samples); training sizes %s",
         len(subsets["train"]), len(subsets["test"]), test_set, len(test), sizes)
write_json({"training_sizes": sizes, "train_on": train_on, "test_set": test_set,
            "training_order": "design" if snakemake.params.ordered else "random",
            "test_samples": len(test), "design_test_samples": len(subsets["test"])},
           snakemake.output.sizes)

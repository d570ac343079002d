"""Rule split_dataset: the seeded train/test split and nested training subsets of a model."""

from metacirc.io import read_table, write_json, write_table
from metacirc.rule_logging import log_to
from metacirc.splitting import train_test_split, training_sizes

log = log_to(snakemake.log[0])
dataset = read_table(snakemake.input.dataset)
split = train_test_split(
    dataset, snakemake.params.test_fraction, snakemake.params.seed, snakemake.params.train_on
)
sizes = training_sizes(split, snakemake.params.training_sizes)
log.info(
    "%d train, %d test; training sizes %s",
    (split.subset == "train").sum(),
    (split.subset == "test").sum(),
    sizes,
)
rows = dataset.set_index("sample_id")
write_table(split, snakemake.output.split)
for subset, target in (("train", snakemake.output.train), ("test", snakemake.output.test)):
    ids = split.loc[split.subset == subset].sort_values("train_rank")["sample_id"]
    write_table(rows.loc[ids].reset_index(), target)
write_json({"training_sizes": sizes, "train_on": snakemake.params.train_on}, snakemake.output.sizes)

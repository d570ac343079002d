"""Shards, merge, physiological filter and train/test split on real Model 3 runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.filtering import apply_filter
from metacirc.io import read_table, write_table
from metacirc.models import load_model
from metacirc.models.base import OK
from metacirc.parameters import ParameterSpaceError
from metacirc.sampling import saltelli_design
from metacirc.simulation import merge_shards, parse_scatteritem, shard_rows, simulate_design
from metacirc.splitting import train_test_split, training_sizes, training_subset


@pytest.fixture(scope="module")
def model():
    return load_model("perfusion")


@pytest.fixture(scope="module")
def design(model):
    return saltelli_design(model.space, 16, False, seed=7)


@pytest.fixture(scope="module")
def simulations(model, design):
    return simulate_design(model, design, batch_size=64)


def _bytes(table: pd.DataFrame, tmp_path, name: str) -> bytes:
    path = tmp_path / f"{name}.parquet"
    write_table(table, path)
    return path.read_bytes()


def test_scatteritem_and_shard_rows_cover_the_design():
    assert parse_scatteritem("3-of-8") == (3, 8)
    with pytest.raises(ValueError, match="i-of-n"):
        parse_scatteritem("3/8")
    rows = [shard_rows(10, i, 3) for i in (1, 2, 3)]
    assert [r.start for r in rows] == [0, 3, 7] and rows[-1].stop == 10


@pytest.mark.parametrize(("shards", "batch_size"), [(1, 7), (3, 64), (5, 3)])
def test_merged_shards_are_bit_identical_whatever_the_count(
    model, design, simulations, shards, batch_size, tmp_path
):
    parts = [
        simulate_design(model, design.iloc[shard_rows(len(design), i, shards)], batch_size)
        for i in range(1, shards + 1)
    ]
    merged = merge_shards(parts[::-1])  # order of arrival does not matter
    pd.testing.assert_frame_equal(merged, simulations, check_exact=True)
    assert _bytes(merged, tmp_path, "merged") == _bytes(simulations, tmp_path, "reference")


def test_merge_detects_a_missing_shard(model, design):
    first = simulate_design(model, design.iloc[:10])
    with pytest.raises(ValueError, match="missing"):
        merge_shards([first, simulate_design(model, design.iloc[20:])])


def test_table_round_trip_keeps_columns_and_status(simulations, tmp_path):
    write_table(simulations, tmp_path / "sims.parquet")
    back = read_table(tmp_path / "sims.parquet")
    pd.testing.assert_frame_equal(back, simulations)
    assert (simulations["status"] == OK).all()


def test_failed_sample_is_kept_with_reason_not_raised(model, design):
    broken = design.iloc[:4].copy()
    first_input = model.sampled_inputs[0]
    broken.loc[broken.index[1], first_input.name] = np.nan
    table = simulate_design(model, broken)
    assert list(table["status"]) == [OK, "invalid_input", OK, OK]
    assert first_input.name in table.loc[1, "reason"]
    assert table.loc[1, model.space.output_columns].isna().all()


def test_filter_counts_each_range(simulations, model):
    name = model.space.scalar_outputs[0].name
    values = simulations[name]
    cut = float(values.median())
    space = model.space.with_ranges({name: [None, cut]})
    dataset, report = apply_filter(simulations, space)
    row = report.set_index("output").loc[name]
    assert row["removed"] == int((values > cut).sum()) > 0
    others = [o.name for o in space.scalar_outputs if o.name != name and o.physiological_range]
    outside_others = np.zeros(len(values), dtype=bool)
    for other in others:
        low, high = space.outputs[[o.name for o in space.outputs].index(other)].physiological_range
        v = simulations[other].to_numpy()
        outside_others |= (v < (low if low is not None else -np.inf)) | (
            v > (high if high is not None else np.inf)
        )
    assert row["removed_only_by_this"] == int(((values > cut).to_numpy() & ~outside_others).sum())
    assert report.iloc[-1]["output"] == "all ranges"
    assert report.iloc[-1]["removed"] == int((~dataset["physiological"]).sum())
    assert not dataset.loc[values > cut, "physiological"].any()


def test_filter_ignores_failed_samples(simulations, model):
    table = simulations.copy()
    table.loc[0, "status"] = "not_converged"
    dataset, _ = apply_filter(table, model.space)
    assert not dataset.loc[0, "physiological"]


def _dataset(n: int, physiological_every: int = 1) -> pd.DataFrame:
    ids = np.arange(n)
    return pd.DataFrame(
        {
            "sample_id": ids,
            "status": np.where(ids % 10 == 9, "not_converged", OK),
            "physiological": (ids % physiological_every) == 0,
        }
    )


def test_split_is_seeded_disjoint_and_nested():
    dataset = _dataset(500)
    split = train_test_split(dataset, 0.2, seed=4, train_on="converged")
    again = train_test_split(dataset, 0.2, seed=4, train_on="converged")
    pd.testing.assert_frame_equal(split, again)
    assert set(split["sample_id"]) == set(dataset.loc[dataset.status == OK, "sample_id"])
    n_test = (split["subset"] == "test").sum()
    assert n_test == round(0.2 * 450)
    small, large = training_subset(split, 50), training_subset(split, 200)
    np.testing.assert_array_equal(large[:50], small)
    assert not set(large) & set(split.loc[split.subset == "test", "sample_id"])
    other = train_test_split(dataset, 0.2, seed=5, train_on="converged")
    assert not split["subset"].equals(other["subset"])


def test_split_pool_follows_train_on():
    dataset = _dataset(400, physiological_every=2)
    split = train_test_split(dataset, 0.25, seed=1, train_on="physiological")
    pool = dataset[(dataset.status == OK) & dataset.physiological]
    assert set(split["sample_id"]) == set(pool["sample_id"])
    with pytest.raises(ValueError, match="train_on must be one of"):
        train_test_split(dataset, 0.25, seed=1, train_on="all")


def test_training_sizes_clip_to_the_training_set():
    split = train_test_split(_dataset(300), 0.2, seed=2, train_on="converged")
    n_train = int((split.subset == "train").sum())
    assert training_sizes(split, [100, 200, 5000]) == [100, 200, n_train]


def test_write_is_atomic_on_failure(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old\n")

    class Boom(pd.DataFrame):
        def to_csv(self, *args, **kwargs):
            args[0].write_text("half")
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_table(Boom({"a": [1]}), target)
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]


def test_written_files_get_ordinary_permissions(tmp_path):
    import os

    write_table(pd.DataFrame({"a": [1.0]}), tmp_path / "table.parquet")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "table.parquet").stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_design_that_does_not_fit_the_model_fails_the_shard(model, design):
    wrong = design.rename(columns={model.sampled_inputs[0].name: "not_an_input"})
    with pytest.raises(ParameterSpaceError, match="not_an_input"):
        simulate_design(model, wrong)

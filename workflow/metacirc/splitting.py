"""Train/test split and nested training subsets, shared by every surrogate.

The pool is the ``ok`` samples (``train_on: converged``) or the physiological ones
(``train_on: physiological``). A seeded permutation of the pool puts the first
``round(test_fraction · n)`` samples in the test set; the others form the training set in
permutation order (``train_rank``), so that the training subset of size ``n`` is
``train_rank < n``: subsets are nested, and every method sees the same ones.

That held-out part of the design is the paper's protocol. An entry with an independent test
set (``test_design``: a design of its own, never trained on) is scored on that set's pool
instead (:func:`independent_test_rows`), and on the held-out rows beside it: a held-out
Saltelli row shares all coordinates but one with a row of its block that is most likely in
the training set, so its metrics are optimistic.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from metacirc.models.base import OK

TRAIN_ON = ("physiological", "converged")


def split_pool(dataset: pd.DataFrame, train_on: str) -> np.ndarray:
    """Boolean mask of the samples that may be used for training and testing."""
    if train_on not in TRAIN_ON:
        raise ValueError(f"train_on must be one of {list(TRAIN_ON)}, got {train_on!r}")
    mask = (dataset["status"] == OK).to_numpy()
    if train_on == "physiological":
        mask = mask & dataset["physiological"].to_numpy(dtype=bool)
    return mask


def train_test_split(
    dataset: pd.DataFrame, test_fraction: float, seed: int, train_on: str,
    ordered: bool = False,
) -> pd.DataFrame:
    """Table ``sample_id, subset ('train'|'test'), train_rank`` over the pool, by ``sample_id``.

    ``train_rank`` is the position in the nested training order (``-1`` for test samples):
    the seeded permutation's, or with ``ordered`` the design's own (``sample_id``) order,
    for designs whose prefixes are designs too (a Sobol' sequence, adaptive waves).
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must lie strictly between 0 and 1, got {test_fraction}")
    ids = dataset.loc[split_pool(dataset, train_on), "sample_id"].to_numpy(dtype=np.int64)
    if ids.size < 2:
        raise ValueError(
            f"only {ids.size} usable samples (train_on={train_on!r}); cannot split them"
        )
    order = np.random.default_rng(seed).permutation(ids.size)
    n_test = max(1, round(test_fraction * ids.size))
    subset = np.full(ids.size, "train", dtype=object)
    rank = np.full(ids.size, -1, dtype=np.int64)
    subset[order[:n_test]] = "test"
    training = np.sort(order[n_test:]) if ordered else order[n_test:]
    rank[training] = np.arange(ids.size - n_test)
    split = pd.DataFrame({"sample_id": ids, "subset": subset.astype(str), "train_rank": rank})
    return split.sort_values("sample_id", kind="stable").reset_index(drop=True)


def training_sizes(split: pd.DataFrame, requested: list[int]) -> list[int]:
    """The sweep's training-set sizes: requested sizes that fit, plus the full set."""
    n_train = int((split["subset"] == "train").sum())
    sizes = sorted({s for s in requested if s < n_train} | {n_train})
    return sizes


def training_subset(split: pd.DataFrame, size: int) -> np.ndarray:
    """``sample_id`` of the nested training subset of ``size`` samples, in training order."""
    train = split[split["subset"] == "train"].sort_values("train_rank")
    if size > len(train):
        raise ValueError(f"training subset of {size} requested, only {len(train)} training samples")
    return train["sample_id"].to_numpy()[:size]


def independent_test_rows(test_dataset: pd.DataFrame, train_on: str) -> pd.DataFrame:
    """The rows of the independent test set that are scored: its pool (``train_on``, the
    same rule as the training pool), in ``sample_id`` order."""
    rows = test_dataset.loc[split_pool(test_dataset, train_on)]
    if len(rows) < 2:
        raise ValueError(
            f"only {len(rows)} usable samples in the independent test set "
            f"(train_on={train_on!r}, {len(test_dataset)} runs); give test_design more runs"
        )
    return rows.sort_values("sample_id", kind="stable").reset_index(drop=True)

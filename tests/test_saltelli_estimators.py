"""The vectorised Saltelli estimators give SALib's numbers, for all outputs at once."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
from metacirc.analysis.saltelli_estimators import bootstrap_indices, saltelli_indices
from metacirc.analysis.sobol import _analyze, _bootstrap_seed
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample


def _problem(d: int) -> dict:
    return {"num_vars": d, "names": [f"x{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}


def _outputs(d: int, m: int, base: int, second_order: bool, seed: int) -> np.ndarray:
    """A nonlinear model with interactions on a SALib Saltelli design, ``(rows, m)``."""
    X = sobol_sample.sample(_problem(d), base, calc_second_order=second_order, seed=seed)
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(d, m))
    Y = np.sin(X @ W) + 3.0 * X[:, :1] * X[:, -1:] + (X**2) @ rng.random((d, m)) + 5.0
    return Y


def _salib(Y: np.ndarray, d: int, second_order: bool, seed: int, conf_level: float,
           num_resamples: int) -> list[dict]:
    results = []
    for k in range(Y.shape[1]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            results.append(sobol_analyze.analyze(
                _problem(d), Y[:, k], calc_second_order=second_order,
                num_resamples=num_resamples, conf_level=conf_level, seed=seed))
    return results


def _assert_matches(fast: dict, salib: list[dict], d: int, second_order: bool,
                    skip: tuple[int, ...] = ()) -> None:
    upper = np.triu_indices(d, k=1)
    for k, S in enumerate(salib):
        if k in skip:
            continue
        for key in ("S1", "S1_conf", "ST", "ST_conf"):
            np.testing.assert_allclose(fast[key][k], S[key], rtol=1e-12, atol=1e-15,
                                       err_msg=f"{key} of output {k}")
        if second_order:
            for key in ("S2", "S2_conf"):
                np.testing.assert_allclose(fast[key][k][upper], S[key][upper], rtol=1e-12,
                                           atol=1e-15, err_msg=f"{key} of output {k}")


@pytest.mark.parametrize(
    ("d", "m", "base", "second_order", "conf_level", "num_resamples", "seed"),
    [
        (3, 4, 256, False, 0.95, 100, 11),
        (3, 4, 256, True, 0.95, 100, 11),
        (5, 3, 128, False, 0.90, 37, 123456789),
        (4, 2, 64, True, 0.99, 20, 7),
        (1, 1, 64, False, 0.5, 8, 3),
    ],
)
def test_equals_salib_analyze(d, m, base, second_order, conf_level, num_resamples, seed):
    Y = _outputs(d, m, base, second_order, seed)
    fast = saltelli_indices(Y, d, second_order, seed, conf_level, num_resamples)
    _assert_matches(fast, _salib(Y, d, second_order, seed, conf_level, num_resamples), d,
                    second_order)
    assert fast["S1"].shape == (m, d)
    assert np.isfinite(fast["S1_conf"]).all() and (fast["S1_conf"] > 0).all()


def test_constant_output_is_nan_and_others_unchanged():
    d = 4
    Y = _outputs(d, 3, 128, True, 5)
    Y[:, 1] = 2.5
    fast = saltelli_indices(Y, d, True, 5, 0.95, 30)
    for key in ("S1", "S1_conf", "ST", "ST_conf", "S2", "S2_conf"):
        assert np.isnan(fast[key][1]).all()
    _assert_matches(fast, _salib(Y, d, True, 5, 0.95, 30), d, True, skip=(1,))
    # The other outputs do not depend on the constant one being there.
    alone = saltelli_indices(Y[:, [0, 2]], d, True, 5, 0.95, 30)
    for key in ("S1", "ST_conf", "S2"):
        np.testing.assert_array_equal(fast[key][[0, 2]], alone[key])


def test_second_order_entries_outside_upper_triangle_are_nan():
    d = 3
    fast = saltelli_indices(_outputs(d, 2, 64, True, 1), d, True, 1, 0.95, 10)
    lower = np.tril_indices(d)
    assert np.isnan(fast["S2"][:, lower[0], lower[1]]).all()
    assert np.isfinite(fast["S2"][:, 0, 1]).all()


def test_deterministic_and_seed_dependent():
    d = 3
    Y = _outputs(d, 2, 128, False, 2)
    first = saltelli_indices(Y, d, False, 42, 0.95, 50)
    again = saltelli_indices(Y.copy(), d, False, 42, 0.95, 50)
    other = saltelli_indices(Y, d, False, 43, 0.95, 50)
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    np.testing.assert_array_equal(first["S1"], other["S1"])         # no bootstrap in S1
    assert not np.array_equal(first["S1_conf"], other["S1_conf"])


@pytest.mark.parametrize("second_order", [False, True])
@pytest.mark.parametrize("max_block_elements", [1, 37, 1000])
def test_block_size_does_not_change_the_result(second_order, max_block_elements):
    d = 4
    Y = _outputs(d, 3, 64, second_order, 9)
    whole = saltelli_indices(Y, d, second_order, 9, 0.9, 25, max_block_elements=10**9)
    blocked = saltelli_indices(Y, d, second_order, 9, 0.9, 25,
                               max_block_elements=max_block_elements)
    for key in whole:
        np.testing.assert_array_equal(whole[key], blocked[key], err_msg=key)


def test_bootstrap_indices_are_salib_draw():
    r = bootstrap_indices(16, 5, 99)
    assert r.shape == (16, 5)
    np.testing.assert_array_equal(r, np.random.default_rng(99).integers(16, size=(16, 5)))
    with pytest.raises(ValueError, match="nonzero"):
        bootstrap_indices(16, 5, 0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_inputs": 3, "second_order": True}, "block size 8"),
        ({"n_inputs": 3, "second_order": False, "conf_level": 1.0}, "conf_level"),
        ({"n_inputs": 3, "second_order": False, "num_resamples": 0}, "num_resamples"),
    ],
)
def test_rejects_bad_arguments(kwargs, message):
    Y = _outputs(3, 1, 2, False, 1)      # 5·2 = 10 rows: not a multiple of 8
    with pytest.raises(ValueError, match=message):
        saltelli_indices(Y, seed=1, **kwargs)


def test_analyze_table_equals_salib_per_output():
    """sobol._analyze (the tables of the Sobol' stages) holds SALib's numbers, row order kept."""
    d, seed = 3, 17
    Y = _outputs(d, 3, 128, True, seed)
    Y[:, 2] = -1.0
    names = ["p", "q", "const"]
    table, pairs = _analyze(_problem(d), Y, names, True, seed, 0.9, 40)
    salib = _salib(Y, d, True, _bootstrap_seed(seed), 0.9, 40)
    assert list(table["output"]) == [n for n in names for _ in range(d)]
    assert list(table["input"]) == _problem(d)["names"] * 3
    for k in range(2):
        rows = table[table["output"] == names[k]]
        for key in ("S1", "S1_conf", "ST", "ST_conf"):
            np.testing.assert_allclose(rows[key].to_numpy(), salib[k][key], rtol=1e-12,
                                       atol=1e-15)
        got = pairs[pairs["output"] == names[k]]
        assert list(zip(got["input"], got["input_2"], strict=True)) == [
            ("x0", "x1"), ("x0", "x2"), ("x1", "x2")]
        np.testing.assert_allclose(got["S2"].to_numpy(),
                                   salib[k]["S2"][np.triu_indices(d, k=1)], rtol=1e-12,
                                   atol=1e-15)
    assert table[table["output"] == "const"][["S1", "ST_conf"]].isna().all().all()
    assert isinstance(pairs, pd.DataFrame) and pairs[pairs["output"] == "const"]["S2"].isna().all()

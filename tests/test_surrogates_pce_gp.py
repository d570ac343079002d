"""The PCE (OpenTURNS) and GP (scikit-learn) surrogates: accuracy on known functions, exact
recovery of a polynomial and of its Sobol' indices, both PCE fitting strategies, save/load,
determinism, the GP's predictive std and ``max_train``, and rejected tables."""

from __future__ import annotations

import itertools
import re
import warnings

import numpy as np
import openturns as ot
import pandas as pd
import pytest
from metacirc.analysis.metrics import q2_score
from metacirc.surrogates import pce as pce_module
from metacirc.surrogates.base import ExtrapolationWarning, InputBound, SurrogateInputError
from metacirc.surrogates.files import SurrogateFileError
from metacirc.surrogates.registry import build_surrogate, load_surrogate
from metacirc.surrogates.threads import limit_threads

ISHIGAMI_INPUTS = [InputBound(f"x{i + 1}", -np.pi, np.pi) for i in range(3)]
PCE_SIZES = (50, 100, 400)  # LARS (n <= lars_max_train = 500)
GP_SIZES = (50, 200, 800)
LARGE = 800  # n > lars_max_train: least squares only

#: bounds of the polynomial test, none of them [0, 1]
POLY_BOUNDS = {"x1": (-1.0, 3.0), "x2": (-0.5, 1.5), "x3": (1.0, 3.0)}
POLY_INPUTS = [InputBound(name, low, high) for name, (low, high) in POLY_BOUNDS.items()]


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def polynomial(x: np.ndarray) -> np.ndarray:
    """1 + 2 x1 - 3 x1 x2 + x3^2."""
    return 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 0] * x[:, 1] + x[:, 2] ** 2


def uniform_table(bounds: list[InputBound], n: int, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    low = np.array([p.low for p in bounds])
    high = np.array([p.high for p in bounds])
    return pd.DataFrame(rng.uniform(low, high, (n, len(bounds))), columns=[p.name for p in bounds])


@pytest.fixture(scope="module")
def ishigami_data():
    train = uniform_table(ISHIGAMI_INPUTS, LARGE, seed=1)
    test = uniform_table(ISHIGAMI_INPUTS, 2000, seed=2)
    return train, pd.DataFrame({"y": ishigami(train.to_numpy())}), test, ishigami(test.to_numpy())


def _fit(method, data, n, overrides=None, seed=0):
    train, outputs, _, _ = data
    surrogate = build_surrogate(method, ISHIGAMI_INPUTS, ["y"], overrides, seed=seed)
    return surrogate.fit(train.iloc[:n], outputs.iloc[:n])


@pytest.fixture(scope="module")
def pce_fits(ishigami_data):
    return {n: _fit("pce", ishigami_data, n) for n in (*PCE_SIZES, LARGE)}


@pytest.fixture(scope="module")
def gp_fits(ishigami_data):
    return {n: _fit("gp", ishigami_data, n) for n in GP_SIZES}


# ---------------------------------------------------------------------- accuracy
@pytest.mark.parametrize(("fits", "sizes", "final"),
                         [("pce_fits", PCE_SIZES, 0.99), ("gp_fits", GP_SIZES, 0.95)])  # fmt: skip
def test_ishigami_q2_rises_with_the_training_size(request, ishigami_data, fits, sizes, final):
    _, _, test, observed = ishigami_data
    fitted = request.getfixturevalue(fits)
    scores = [q2_score(observed, fitted[n].predict(test)["y"].to_numpy()) for n in sizes]
    assert all(a < b for a, b in itertools.pairwise(scores)), scores
    assert scores[-1] > final, scores


def test_pce_uses_lars_on_small_samples_and_least_squares_on_large_ones(ishigami_data, pce_fits):
    _, _, test, observed = ishigami_data
    small, large = pce_fits[PCE_SIZES[0]].info["outputs"]["y"], pce_fits[LARGE].info["outputs"]["y"]
    assert small["strategy"] == "lars"
    assert small["terms"] < small["basis_size"]  # sparse: LARS kept a subset of the basis
    assert large["strategy"] == "least_squares"  # 800 > lars_max_train: least squares only
    for record in (small, large):
        assert set(record) == {"degree", "q", "basis_size", "terms", "strategy", "loo_error"}
        assert 0.0 < record["loo_error"] < 1.0
    assert q2_score(observed, pce_fits[LARGE].predict(test)["y"].to_numpy()) > 0.999


# ---------------------------------------------------------------------- exact polynomial
def _polynomial_sobol() -> tuple[np.ndarray, np.ndarray]:
    """First-order and total indices of 1 + 2 x1 - 3 x1 x2 + x3^2, x_i uniform on bounds.

    With x_i = m_i + e_i: y - E y = (2 - 3 m2) e1 - 3 m1 e2 - 3 e1 e2 + (x3^2 - E x3^2), four
    uncorrelated parts of variances V1 = (2 - 3 m2)^2 v1, V2 = 9 m1^2 v2, V12 = 9 v1 v2 and
    V3 = E x3^4 - (E x3^2)^2, with m_i, v_i the mean and variance of U(low_i, high_i).
    """
    (a1, b1), (a2, b2), (a3, b3) = POLY_BOUNDS.values()
    m1, m2 = (a1 + b1) / 2, (a2 + b2) / 2
    v1, v2 = (b1 - a1) ** 2 / 12, (b2 - a2) ** 2 / 12

    def moment(k: int) -> float:  # E x3^k
        return (b3 ** (k + 1) - a3 ** (k + 1)) / ((k + 1) * (b3 - a3))

    V1, V2, V12 = (2 - 3 * m2) ** 2 * v1, 9 * m1**2 * v2, 9 * v1 * v2
    V3 = moment(4) - moment(2) ** 2
    total = V1 + V2 + V12 + V3
    return np.array([V1, V2, V3]) / total, np.array([V1 + V12, V2 + V12, V3]) / total


@pytest.fixture(scope="module")
def polynomial_pce():
    """PCE of the polynomial ``y`` and of ``w = 5 - x2`` (their bases differ)."""
    train = uniform_table(POLY_INPUTS, 60, seed=3)
    x = train.to_numpy()
    outputs = pd.DataFrame({"y": polynomial(x), "w": 5.0 - x[:, 1]})
    return build_surrogate("pce", POLY_INPUTS, ["y", "w"]).fit(train, outputs)


def test_pce_recovers_a_polynomial_and_its_sobol_indices(polynomial_pce):
    test = uniform_table(POLY_INPUTS, 500, seed=4)
    x = test.to_numpy()
    predicted = polynomial_pce.predict(test)
    for name, exact in (("y", polynomial(x)), ("w", 5.0 - x[:, 1])):
        error = np.max(np.abs(predicted[name].to_numpy() - exact))
        assert error < 1e-8 * np.max(np.abs(exact)), name
    records = polynomial_pce.info["outputs"]
    assert records["y"]["terms"] == 6  # 1, z1, z2, z3, z1 z2, z3^2: round-off is truncated
    assert records["w"]["terms"] == 2  # 1, z2
    first, total = _polynomial_sobol()
    result, linear = polynomial_pce.chaos_results
    assert isinstance(result, ot.FunctionalChaosResult)
    sobol = ot.FunctionalChaosSobolIndices(result)
    np.testing.assert_allclose([sobol.getSobolIndex(i) for i in range(3)], first, atol=1e-6)
    np.testing.assert_allclose([sobol.getSobolTotalIndex(i) for i in range(3)], total, atol=1e-6)
    sobol = ot.FunctionalChaosSobolIndices(linear)
    np.testing.assert_allclose([sobol.getSobolIndex(i) for i in range(3)], [0, 1, 0], atol=1e-9)
    # the OpenTURNS metamodels are the expansions that predict() evaluates
    for name, chaos in zip(("y", "w"), (result, linear), strict=True):
        via_openturns = np.array(chaos.getMetaModel()(x)).ravel()
        np.testing.assert_allclose(via_openturns, predicted[name], rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------- save, load, seeds
@pytest.mark.parametrize(("fits", "n"), [("pce_fits", PCE_SIZES[0]), ("pce_fits", LARGE),
                                         ("gp_fits", GP_SIZES[1])])  # fmt: skip
def test_save_then_load_predicts_identically(request, ishigami_data, tmp_path, fits, n):
    surrogate = request.getfixturevalue(fits)[n]
    test = ishigami_data[2]
    surrogate.save(tmp_path / "fitted")
    loaded = load_surrogate(tmp_path / "fitted")
    assert type(loaded) is type(surrogate) and loaded.info == surrogate.info
    assert np.array_equal(loaded.predict(test).to_numpy(), surrogate.predict(test).to_numpy())
    if surrogate.has_std:
        assert np.array_equal(loaded.predict_std(test).to_numpy(),
                              surrogate.predict_std(test).to_numpy())  # fmt: skip
    else:
        indices = [ot.FunctionalChaosSobolIndices(r).getSobolIndex(0)
                   for r in (surrogate.chaos_results[0], loaded.chaos_results[0])]  # fmt: skip
        assert indices[0] == indices[1]


@pytest.mark.parametrize("method", ["pce", "gp"])
def test_fits_with_the_same_seed_predict_identically(ishigami_data, method):
    test = ishigami_data[2]
    first, second = (_fit(method, ishigami_data, 100, seed=7) for _ in range(2))
    assert np.array_equal(first.predict(test).to_numpy(), second.predict(test).to_numpy())


# ---------------------------------------------------------------------- GP specifics
def test_gp_std_is_positive_and_smaller_at_training_points(ishigami_data, gp_fits):
    train, _, test, _ = ishigami_data
    surrogate = gp_fits[GP_SIZES[1]]
    at_train = surrogate.predict_std(train.iloc[: GP_SIZES[1]])["y"].to_numpy()
    elsewhere = surrogate.predict_std(test)["y"].to_numpy()
    assert np.all(at_train > 0) and np.all(elsewhere > 0)
    assert np.median(at_train) < 0.5 * np.median(elsewhere)
    info = surrogate.info
    assert {"kernel", "log_marginal_likelihood"} <= set(info) and "RBF" in info["kernel"]


def test_gp_std_is_in_physical_units(ishigami_data):
    train, outputs, test, _ = ishigami_data
    both = pd.DataFrame({"y": outputs["y"], "y_mm": 1000.0 * outputs["y"]})
    surrogate = build_surrogate("gp", ISHIGAMI_INPUTS, ["y", "y_mm"]).fit(train[:60], both[:60])
    std = surrogate.predict_std(test.iloc[:50])
    np.testing.assert_allclose(std["y_mm"], 1000.0 * std["y"], rtol=1e-9)
    mean = surrogate.predict(test.iloc[:50])
    np.testing.assert_allclose(mean["y_mm"], 1000.0 * mean["y"], rtol=1e-9)


def test_gp_refuses_more_rows_than_max_train(ishigami_data):
    train, outputs, _, _ = ishigami_data
    surrogate = build_surrogate("gp", ISHIGAMI_INPUTS, ["y"], {"max_train": 20})
    with pytest.raises(SurrogateInputError, match="max_train"):
        surrogate.fit(train.iloc[:21], outputs.iloc[:21])


# ---------------------------------------------------------------------- bad tables
@pytest.mark.parametrize("method", ["pce", "gp"])
def test_bad_tables_are_rejected_with_the_column_named(ishigami_data, method):
    train, outputs, _, _ = ishigami_data
    x, y = train.iloc[:40], outputs.iloc[:40]
    surrogate = build_surrogate(method, ISHIGAMI_INPUTS, ["y"])
    with pytest.raises(SurrogateInputError, match="x2"):
        surrogate.fit(x.drop(columns="x2"), y)
    with pytest.raises(SurrogateInputError, match="x4"):
        surrogate.fit(x.assign(x4=1.0), y)
    with pytest.raises(SurrogateInputError, match="x3"):
        surrogate.fit(x.assign(x3=np.where(np.arange(40) == 5, np.nan, x["x3"])), y)
    with pytest.raises(SurrogateInputError, match="'y'"):
        surrogate.fit(x, y.assign(y=np.nan))
    surrogate.fit(x, y)
    with pytest.raises(SurrogateInputError, match="x1"):
        surrogate.predict(x.drop(columns="x1"))


@pytest.mark.parametrize(("method", "setting", "value"), [
    ("pce", "q_values", [0.0]), ("pce", "q_values", []), ("pce", "max_degree", 0),
    ("pce", "max_degree", -1), ("pce", "lars_max_ratio", 1.0), ("gp", "noise_level", -1),
    ("gp", "max_train", 1), ("gp", "restarts", "two"),
])  # fmt: skip
def test_bad_settings_are_rejected_by_name_before_fitting(method, setting, value):
    message = re.escape(f"{setting}: {value!r} is not allowed; allowed: ")
    with pytest.raises(ValueError, match=message):
        build_surrogate(method, ISHIGAMI_INPUTS, ["y"], {setting: value})


def test_pce_fits_a_constant_output_exactly_and_names_a_constant_input(ishigami_data):
    train, outputs, test, _ = ishigami_data
    x, y = train.iloc[:200], outputs.iloc[:200]
    pce = build_surrogate("pce", ISHIGAMI_INPUTS, ["y", "flat"]).fit(x, y.assign(flat=3.5))
    assert pce.info["outputs"]["flat"]["degree"] == 0
    np.testing.assert_array_equal(pce.predict(test.iloc[:20])["flat"], 3.5)
    with pytest.raises(SurrogateInputError, match=r"input\(s\) \['x2'\] take a single value"):
        build_surrogate("pce", ISHIGAMI_INPUTS, ["y"]).fit(x.assign(x2=0.5), y)


@pytest.mark.parametrize("method", ["pce", "gp"])
def test_a_truncated_state_file_is_an_error_naming_it(ishigami_data, tmp_path, method):
    train, outputs, _, _ = ishigami_data
    surrogate = build_surrogate(method, ISHIGAMI_INPUTS, ["y"]).fit(train.iloc[:60],
                                                                    outputs.iloc[:60])
    surrogate.save(tmp_path / method)
    state = next(p for p in (tmp_path / method).iterdir()
                 if p.name not in ("surrogate.json", "timing.json"))
    state.write_bytes(state.read_bytes()[:40])
    with pytest.raises(SurrogateFileError, match=re.escape(str(state))):
        load_surrogate(tmp_path / method)
    spec = tmp_path / method / "surrogate.json"
    spec.write_text(spec.read_text()[:30])
    with pytest.raises(SurrogateFileError, match=r"surrogate\.json"):
        load_surrogate(tmp_path / method)


def test_predicting_outside_the_bounds_warns_once_naming_the_input(ishigami_data):
    train, outputs, test, _ = ishigami_data
    pce = build_surrogate("pce", ISHIGAMI_INPUTS, ["y"]).fit(train.iloc[:100], outputs.iloc[:100])
    outside = test.iloc[:10].assign(x2=np.where(np.arange(10) < 3, 2 * np.pi, test["x2"].iloc[:10]))
    with pytest.warns(ExtrapolationWarning) as caught:
        pce.predict(outside)
    assert len(caught) == 1
    assert "3 of 10 input row(s)" in str(caught[0].message)
    assert "x2 up to 50 % of its range above its high bound 3.14159" in str(caught[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pce.predict(test.iloc[:10])  # inside: no warning


@pytest.mark.parametrize(("method", "state"), [("pce", "pce.npz"),
                                               ("gp", "gaussian_process.pkl")])  # fmt: skip
def test_the_same_fit_saves_the_same_bytes(ishigami_data, tmp_path, method, state):
    train, outputs, _, _ = ishigami_data
    for k in range(2):
        surrogate = build_surrogate(method, ISHIGAMI_INPUTS, ["y"], seed=3)
        surrogate.fit(train.iloc[:100], outputs.iloc[:100]).save(tmp_path / str(k))
    for name in ("surrogate.json", state):
        assert (tmp_path / "0" / name).read_bytes() == (tmp_path / "1" / name).read_bytes()
    assert "fit_seconds" in (tmp_path / "0" / "timing.json").read_text()


def test_limit_threads_caps_openturns():
    limit_threads(1)
    assert ot.TBB.GetThreadsNumber() == 1


# ---------------------------------------------------------------------- LARS against OpenTURNS
def _openturns_lars(z: np.ndarray, y: np.ndarray, terms: np.ndarray):
    """The oracle: OpenTURNS' selection as the package ran it before its own LARS.

    Returns the rows of ``terms`` selected by ``LeastSquaresMetaModelSelection`` (``LARS``,
    ``CorrectedLeaveOneOut``, Cholesky, error factor 1.2), its smallest LOO error, the
    entry order of ``LARS``' path, and a function giving OpenTURNS' corrected LOO error of
    least squares on given rows.
    """
    n, d = z.shape
    basis = ot.OrthogonalProductPolynomialFactory([ot.LegendreFactory()] * d,
                                                  ot.LinearEnumerateFunction(d))  # fmt: skip
    functions = [basis.build(rank) for rank in pce_module._linear_ranks(terms)]
    sample, output, weights = ot.Sample(z), ot.Sample(y[:, None]), ot.Point(n, 1.0 / n)
    proxy = ot.DesignProxy(sample, functions)
    everything = ot.Indices(list(range(len(terms))))
    method, factor = ("LeastSquaresMetaModelSelection-DecompositionMethod",
                      "LeastSquaresMetaModelSelection-MaximumErrorFactor")  # fmt: skip
    previous = ot.ResourceMap.GetAsString(method), ot.ResourceMap.GetAsScalar(factor)
    try:
        ot.ResourceMap.SetAsString(method, "Cholesky")
        ot.ResourceMap.SetAsScalar(factor, 1.2)
        selection = ot.LeastSquaresMetaModelSelection(sample, output, weights, functions,
                                                      everything, ot.LARS(),
                                                      ot.CorrectedLeaveOneOut())  # fmt: skip
        selection.run(proxy)
    finally:
        ot.ResourceMap.SetAsString(method, previous[0])
        ot.ResourceMap.SetAsScalar(factor, previous[1])
    selected = np.flatnonzero(np.array(selection.getCoefficients()) != 0.0)
    sequence = ot.LARS().build(sample, output, functions, everything)
    order = [int(list(sequence.getIndices(k))[-1]) for k in range(sequence.getSize())]

    def loo(rows: np.ndarray) -> float:
        return ot.CorrectedLeaveOneOut().run(output, weights, ot.Indices([int(r) for r in rows]),
                                             proxy)  # fmt: skip

    return selected, selection.getRelativeError() * n, order, loo


def _noisy_polynomial(n: int, d: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` uniform points of [-1, 1]^d and a sparse polynomial of them plus noise and a sine."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-1.0, 1.0, (n, d))
    y = (2.0 + 1.5 * z[:, 0] - 0.8 * z[:, 1] * z[:, 2] + 0.6 * z[:, 3] ** 3
         + 0.3 * np.sin(3.0 * z[:, -1]) + 0.05 * rng.standard_normal(n))  # fmt: skip
    return z, y


def _liver_sample(n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Model 1 (liver) simulated at ``n`` uniform points: standardised inputs, two outputs."""
    from metacirc.models import load_model

    model = load_model("liver")
    bounds = model.sampled_inputs
    table = uniform_table(bounds, n, seed=5)
    result = model.simulate(table)
    ok = (result["status"] == "ok").to_numpy()
    low, high = np.array([p.low for p in bounds]), np.array([p.high for p in bounds])
    z = 2.0 * (table.to_numpy()[ok] - low) / (high - low) - 1.0
    return z, {name: result[name].to_numpy()[ok] for name in ("cardiac_output", "portal_pressure")}


def _lars_problems():
    """(name, z, y, q, size): small seeded problems where LARS runs (P > n / lars_max_ratio)."""
    problems = []
    settings = ((60, 4, 1.0, 70, 11), (90, 5, 1.0, 126, 12), (120, 6, 0.75, 150, 13))
    for n, d, q, size, seed in settings:
        z, y = _noisy_polynomial(n, d, seed)
        problems.append((f"polynomial_d{d}_n{n}", z, y, q, size))
    z, outputs = _liver_sample(90)
    for name, y in outputs.items():
        problems.append((f"liver_{name}", z, y, 1.0, 190))  # the 190 terms of degree <= 2
    return problems


@pytest.fixture(scope="module")
def lars_problems():
    return _lars_problems()


def test_lars_selects_the_terms_openturns_selects(lars_problems):
    for name, z, y, q, size in lars_problems:
        terms = pce_module._multi_indices(z.shape[1], q, size)
        design = pce_module._design(z, terms)
        path = pce_module._lars_path(design, design @ design.T, y)
        selected, error, order, loo = _openturns_lars(z, y, terms)
        assert len(selected) > 1, name  # a real selection, not only the mean
        steps = len(path.errors)
        assert list(path.order) == order[:steps], name  # the same terms enter in the same order
        np.testing.assert_array_equal(np.sort(path.order[: path.best]), selected, err_msg=name)
        assert path.errors[path.best - 1] == pytest.approx(error, rel=1e-8), name
        for k in sorted({1, 2, steps // 3, steps // 2, steps - 1, steps}):
            assert path.errors[k - 1] == pytest.approx(loo(path.order[:k]), rel=1e-8), (name, k)


def test_lars_candidates_refit_the_selected_terms(lars_problems):
    _, z, y, q, size = lars_problems[1]
    found = pce_module._lars_candidates(z, y[:, None], q, 4, size, np.array([True]))[0]
    terms = pce_module._multi_indices(z.shape[1], q, size)
    selected, error, _, _ = _openturns_lars(z, y, terms)
    assert found.strategy == "lars" and found.basis_size == size
    np.testing.assert_array_equal(found.terms, terms[selected])
    assert found.loo_error == pytest.approx(error, rel=1e-8)  # the refit's LOO is the path's
    design = pce_module._design(z, found.terms)
    expected = np.linalg.lstsq(design.T, y, rcond=None)[0]
    np.testing.assert_allclose(found.coefficients, expected, rtol=1e-8, atol=1e-10)


def test_pce_fit_does_not_depend_on_the_thread_count():
    inputs = [InputBound(f"x{i + 1}", -1.0, 1.0) for i in range(6)]
    z, y = _noisy_polynomial(200, 6, seed=14)
    train = pd.DataFrame(z, columns=[p.name for p in inputs])
    outputs = pd.DataFrame({"y": y, "y2": y**2})
    test = uniform_table(inputs, 500, seed=15)
    fits = [build_surrogate("pce", inputs, ["y", "y2"], seed=1, threads=t).fit(train, outputs)
            for t in (1, 2)]  # fmt: skip
    assert fits[0].info["outputs"]["y"]["strategy"] == "lars"
    assert fits[0].info == fits[1].info
    assert np.array_equal(fits[0].predict(test).to_numpy(), fits[1].predict(test).to_numpy())
    limit_threads(1)


def test_lars_stops_before_a_term_dependent_on_the_active_ones():
    # inputs on a 3-point grid: P3 equals P1 there, so the basis of degree 4 has rank 9 of
    # 15; OpenTURNS' Cholesky update raises here, the path ends before the dependent term
    rng = np.random.default_rng(3)
    z = rng.choice(np.array([-1.0, 0.0, 1.0]), (45, 2))
    y = 1.0 + z[:, 0] + 0.5 * z[:, 0] * z[:, 1] + 0.1 * rng.standard_normal(45)
    terms = pce_module._multi_indices(2, 1.0, 15)
    design = pce_module._design(z, terms)
    path = pce_module._lars_path(design, design @ design.T, y)
    assert np.linalg.matrix_rank(design[path.order]) == len(path.order) < 15
    assert np.all(np.isfinite(path.errors)) and 1 <= path.best <= len(path.order)
    found = pce_module._lars_candidates(z, y[:, None], 1.0, 4, 15, np.array([True]))[0]
    assert np.isfinite(found.loo_error) and len(found.terms) == path.best

"""Sobol' indices: analytic cases (Ishigami, linear, polynomial chaos), failed runs, plots."""

from __future__ import annotations

import numpy as np
import openturns as ot
import pandas as pd
import pytest
from metacirc.analysis.sobol import (
    COLUMNS,
    ENSEMBLE_COLUMNS,
    SECOND_ORDER_COLUMNS,
    coverage,
    ensemble_sobol,
    saltelli_evaluations,
    sobol_from_design,
    sobol_from_pce,
    sobol_indices,
)
from metacirc.parameters import parse_parameter_space
from metacirc.plots.sensitivity import plot_signal_indices, plot_sobol_bars, plot_sobol_heatmaps
from metacirc.sampling import saltelli_design
from oracles import second_order_from_design
from SALib.analyze import sobol as salib_sobol

ISHIGAMI = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-np.pi, np.pi]] * 3}
ISHIGAMI_S1 = [0.3139, 0.4424, 0.0]
ISHIGAMI_ST = [0.5576, 0.4424, 0.2437]
ISHIGAMI_S13 = 0.2437


def ishigami(X: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def test_ishigami_indices_match_the_analytic_values():
    table = sobol_indices(ishigami, ISHIGAMI, 2**13, seed=1, output_names=["y"])
    assert list(table.columns) == list(COLUMNS)
    assert list(table["input"]) == ["x1", "x2", "x3"]
    assert (table["output"] == "y").all()
    np.testing.assert_allclose(table["S1"], ISHIGAMI_S1, atol=0.02)
    np.testing.assert_allclose(table["ST"], ISHIGAMI_ST, atol=0.02)
    assert (table["S1_conf"] > 0).all() and (table["ST_conf"] < 0.05).all()


def test_same_seed_gives_the_same_indices_and_intervals_even_seed_zero():
    first = sobol_indices(ishigami, ISHIGAMI, 2**8, seed=0)
    pd.testing.assert_frame_equal(first, sobol_indices(ishigami, ISHIGAMI, 2**8, seed=0))
    assert not first.equals(sobol_indices(ishigami, ISHIGAMI, 2**8, seed=1))


def test_several_outputs_are_analysed_from_one_batched_call():
    calls = []

    def two_outputs(X):
        calls.append(len(X))
        return np.column_stack([ishigami(X), X[:, 1]])

    table = sobol_indices(two_outputs, ISHIGAMI, 2**10, seed=2, output_names=["ish", "lin"])
    assert calls == [5 * 2**10]
    linear = table[table["output"] == "lin"]
    np.testing.assert_allclose(linear["S1"], [0, 1, 0], atol=0.02)
    np.testing.assert_allclose(linear["ST"], [0, 1, 0], atol=0.02)


SPACE = parse_parameter_space(
    {
        "name": "toy",
        "inputs": [
            {"name": name, "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
             "description": "an input"}
            for name in ("a", "b", "c")
        ],
        "outputs": [{"name": "y", "unit": "1", "description": "an output"}],
    },
    "toy.yaml",
)
WEIGHTS = np.array([1.0, 2.0, 3.0])


def _simulate(design: pd.DataFrame) -> pd.DataFrame:
    X = design[["a", "b", "c"]].to_numpy()
    return pd.DataFrame({"sample_id": design["sample_id"], "status": "ok",
                         "y": X @ WEIGHTS, "z": X[:, 0] * X[:, 1]})


def test_failed_runs_drop_their_whole_base_sample_block():
    design = saltelli_design(SPACE, 2**10, second_order=False, seed=5)
    results = _simulate(design)
    block = 3 + 2
    results.loc[[7, 8, 100], "status"] = "not_converged"  # 7 and 8 share block 1
    results.loc[523, "y"] = np.nan  # block 104
    results = results.drop(index=[2000]).sample(frac=1.0, random_state=0)  # block 400
    problem = SPACE.salib_problem()

    table, info = sobol_from_design(design, results, problem, ["y", "z"], False, seed=3)

    assert info == {"blocks_total": 1024, "blocks_kept": 1020, "blocks_dropped": 4}
    dropped = {1, 20, 104, 400}
    keep = np.repeat([k not in dropped for k in range(1024)], block)
    y = _simulate(design)["y"].to_numpy()[keep]
    direct = salib_sobol.analyze(problem, y, calc_second_order=False, seed=12345)
    np.testing.assert_allclose(table[table["output"] == "y"]["ST"], direct["ST"], rtol=1e-12)
    analytic = WEIGHTS**2 / np.sum(WEIGHTS**2)
    np.testing.assert_allclose(table[table["output"] == "y"]["S1"], analytic, atol=0.02)
    np.testing.assert_allclose(table[table["output"] == "y"]["ST"], analytic, atol=0.02)
    assert table[table["output"] == "z"]["ST"].iloc[2] == pytest.approx(0.0, abs=1e-3)


def test_a_design_that_does_not_match_second_order_is_rejected():
    design = saltelli_design(SPACE, 2**4, second_order=False, seed=0)  # 5·16 rows = 10 blocks of 8
    with pytest.raises(ValueError, match=r"not a .*Saltelli design"):
        sobol_from_design(design, _simulate(design), SPACE.salib_problem(), ["y"], True, seed=0)
    with pytest.raises(ValueError, match="lacks column"):
        sobol_from_design(design, _simulate(design), SPACE.salib_problem(), ["w"], False, seed=0)


def test_second_order_indices_of_ishigami():
    design, results = saltelli_evaluations(ishigami, ISHIGAMI, 2**12, seed=4, second_order=True,
                                           output_names=["y"])
    assert len(design) == 8 * 2**12 and (results["status"] == "ok").all()
    pairs, info = second_order_from_design(design, results, ISHIGAMI, ["y"], seed=4)
    assert list(pairs.columns) == list(SECOND_ORDER_COLUMNS)
    assert info["blocks_dropped"] == 0
    s2 = pairs.set_index(["input", "input_2"])["S2"]
    assert s2[("x1", "x3")] == pytest.approx(ISHIGAMI_S13, abs=0.05)
    assert abs(s2[("x1", "x2")]) < 0.05 and abs(s2[("x2", "x3")]) < 0.05
    table, _ = sobol_from_design(design, results, ISHIGAMI, ["y"], True, seed=4)
    np.testing.assert_allclose(table["ST"], ISHIGAMI_ST, atol=0.03)


def _legendre_chaos(function, outputs: int) -> ot.FunctionalChaosResult:
    ot.RandomGenerator.SetSeed(0)
    distribution = ot.JointDistribution([ot.Uniform(-1.0, 1.0)] * 3)
    X = distribution.getSample(120)
    Y = ot.Sample(np.asarray(function(np.array(X))).reshape(-1, outputs))
    basis = ot.OrthogonalProductPolynomialFactory([ot.LegendreFactory()] * 3)
    size = basis.getEnumerateFunction().getBasisSizeFromTotalDegree(3)
    algorithm = ot.FunctionalChaosAlgorithm(X, Y, distribution, ot.FixedStrategy(basis, size),
                                            ot.LeastSquaresStrategy())
    algorithm.run()
    return algorithm.getResult()


def test_pce_indices_equal_the_analytic_indices_of_a_polynomial():
    # f = x1 + 2·x2 + x1·x3 on U(−1, 1)³: variances 1/3, 4/3 and 1/9 of a total 16/9
    def polynomial(X):
        return np.column_stack([X[:, 0] + 2 * X[:, 1] + X[:, 0] * X[:, 2], X[:, 1] ** 2])

    table = sobol_from_pce([_legendre_chaos(polynomial, 2)], ["f", "g"], ["x1", "x2", "x3"])
    assert list(table.columns) == list(COLUMNS)
    f = table[table["output"] == "f"]
    np.testing.assert_allclose(f["S1"], [3 / 16, 12 / 16, 0.0], atol=1e-6)
    np.testing.assert_allclose(f["ST"], [4 / 16, 12 / 16, 1 / 16], atol=1e-6)
    g = table[table["output"] == "g"]
    np.testing.assert_allclose(g["S1"], [0.0, 1.0, 0.0], atol=1e-6)
    assert table["S1_conf"].isna().all() and table["ST_conf"].isna().all()
    with pytest.raises(ValueError, match="output marginals"):
        sobol_from_pce([_legendre_chaos(polynomial, 2)], ["f"], ["x1", "x2", "x3"])


def test_ensemble_interval_covers_the_reference():
    members = [lambda X, a=a: ishigami(X, a=a) for a in (6.8, 7.0, 7.2)]
    ensemble = ensemble_sobol(members, ISHIGAMI, 2**10, seed=6, output_names=["y"])
    assert list(ensemble.columns) == list(ENSEMBLE_COLUMNS)
    assert (ensemble["members"] == 3).all()
    assert (ensemble["ST_low"] <= ensemble["ST"]).all()
    assert (ensemble["ST"] <= ensemble["ST_high"]).all()
    reference = pd.DataFrame({"output": "y", "input": ["x1", "x2", "x3"],
                              "S1": ISHIGAMI_S1, "ST": ISHIGAMI_ST})
    assert coverage(reference, ensemble, "ST") == 1.0
    assert coverage(reference, ensemble, "S1") == 1.0
    assert coverage(reference.assign(ST=reference["ST"] + 0.5), ensemble) == 0.0


def test_sensitivity_plots_write_png_and_pdf(tmp_path):
    rng = np.random.default_rng(0)
    inputs, outputs = ["pvr", "svr", "t_ao"], ["p_ao_mean", "sv_lv"]
    rows = [(source, o, i, s1, 0.02, s1 + 0.05, 0.03)
            for source in ("0d", "nn", "pce") for o in outputs for i in inputs
            for s1 in [rng.uniform(0, 0.6)]]
    table = pd.DataFrame(rows, columns=["source", *COLUMNS])
    table.loc[table["source"] == "pce", ["S1_conf", "ST_conf"]] = np.nan
    targets = [tmp_path / "heat.png", tmp_path / "bars.png", tmp_path / "signal.png"]
    plot_sobol_heatmaps(table, "pah", targets[0])
    plot_sobol_bars(table, "sv_lv", targets[1])
    times = np.linspace(0.0, 1.0, 20)
    signal = pd.DataFrame(
        [("nn", f"concentration_{k:03d}", i, 0.3 * t, 0.0, 0.5 * t, 0.0)
         for k, t in enumerate(times) for i in inputs],
        columns=["source", *COLUMNS])
    plot_signal_indices(signal, times, targets[2])
    for png in targets:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 5000
        assert png.with_suffix(".pdf").read_bytes()[:4] == b"%PDF"
    with pytest.raises(ValueError, match=r"must end in \.png"):
        plot_sobol_bars(table, "sv_lv", tmp_path / "bars.svg")


def test_sensitivity_sources_are_the_method_names_and_pce_indices_are_analytic():
    """Each metamodel's rows carry its method name (a signal metamodel's too, not "nn");
    a method with analytic_sobol gives its indices from its coefficients."""
    from metacirc.stages.sensitivity_analysis import sensitivity_study
    from metacirc.surrogates.registry import build_surrogate

    space = parse_parameter_space({
        "name": "toy",
        "inputs": [{"name": f"x{k}", "unit": "1", "low": 0.0, "high": 1.0, "default": 0.5,
                    "description": "an input"} for k in (1, 2)],
        "outputs": [
            {"name": "y", "unit": "1", "description": "linear"},
            {"name": "s", "unit": "1", "description": "a signal", "size": 3},
        ],
    })  # fmt: skip
    design = saltelli_design(space, 64, False, seed=1)
    x = design[["x1", "x2"]].to_numpy()
    simulations = pd.DataFrame({"sample_id": design["sample_id"], "status": "ok",
                                "y": 2 * x[:, 0] + x[:, 1]})
    for k in range(3):
        simulations[f"s_{k}"] = (k + 1) * x[:, 0] + x[:, 1] ** 2
    train = design.iloc[:120]
    pce = build_surrogate("pce", space.sampled_inputs, ["y"]).fit(
        train[["x1", "x2"]], simulations.iloc[:120][["y"]])
    signal = build_surrogate("gp", space.sampled_inputs, ["s_0", "s_1", "s_2"]).fit(
        train[["x1", "x2"]], simulations.iloc[:120][["s_0", "s_1", "s_2"]])
    signal.method_name = "lstm"  # stands for the signal metamodel: only its name matters
    settings = {"nn_base_samples": 64, "bootstrap_resamples": 10, "conf_level": 0.95}
    result = sensitivity_study(space, design, simulations, False, {"pce": pce}, signal,
                               settings, seed=2)  # fmt: skip
    assert list(dict.fromkeys(result.table["source"])) == ["0d", "pce"]
    assert list(dict.fromkeys(result.signal_table["source"])) == ["0d", "lstm"]
    assert "signal_lstm" in result.seconds and "pce" in result.seconds
    pce_st = result.table[result.table["source"] == "pce"].set_index("input")["ST"]
    assert pce_st["x1"] == pytest.approx(0.8, abs=1e-6)  # var(2 x1) / var(2 x1 + x2) = 4/5

"""The GP's log-marginal-likelihood gradient (metacirc.surrogates.gp.lml_and_gradient)
against scikit-learn's and against finite differences, and the fit it drives."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.surrogates.base import InputBound
from metacirc.surrogates.gp import (
    GaussianProcessSurrogate,
    SharedKernelRegressor,
    lml_and_gradient,
    shared_kernel,
)
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

D = 4


def _kernel(d: int = D) -> ConstantKernel:
    return ConstantKernel(1.5, (1e-3, 1e3)) * RBF(np.full(d, 2.0), (2e-2, 2e3)) + WhiteKernel(
        1e-3, (1e-10, 1e-1))


def _data(n: int = 60, m: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, size=(n, D))
    y = np.column_stack([np.sin(2.0 * x[:, 0]) + x[:, 1] * x[:, 2], x[:, 3] ** 2 - x[:, 0],
                         np.cos(x @ rng.normal(size=D))])[:, :m]
    return x, (y - y.mean(axis=0)) / y.std(axis=0)


def _sklearn(kernel, x: np.ndarray, y: np.ndarray) -> GaussianProcessRegressor:
    """A scikit-learn regressor set up to evaluate its likelihood on (x, y) at any theta."""
    regressor = GaussianProcessRegressor(kernel)
    regressor.kernel_ = kernel.clone_with_theta(kernel.theta)
    regressor.X_train_, regressor.y_train_ = x, y
    return regressor


@pytest.mark.parametrize("m", [1, 3])
@pytest.mark.parametrize("shift", [0.0, 0.7, -1.3])
def test_likelihood_equals_and_gradient_agrees_with_scikit_learn(m, shift):
    x, y = _data(m=m)
    y = y[:, 0] if m == 1 else y
    kernel = _kernel()
    theta = kernel.theta + shift * np.linspace(-1.0, 1.0, kernel.theta.size)
    expected, expected_gradient = _sklearn(kernel, x, y).log_marginal_likelihood(theta, True)
    value, gradient = lml_and_gradient(kernel.clone_with_theta(theta), x, y, 1e-10)
    assert value == expected  # the same operations, the same bits
    assert gradient.shape == expected_gradient.shape == (D + 2,)
    np.testing.assert_allclose(gradient, expected_gradient, rtol=1e-9,
                               atol=1e-9 * np.abs(expected_gradient).max())


def test_gradient_matches_finite_differences():
    x, y = _data()
    kernel = _kernel().clone_with_theta(_kernel().theta + 0.3)
    _, gradient = lml_and_gradient(kernel, x, y, 1e-10)
    step = 1e-6
    for k in range(kernel.theta.size):
        up, down = kernel.theta.copy(), kernel.theta.copy()
        up[k] += step
        down[k] -= step
        difference = (lml_and_gradient(kernel.clone_with_theta(up), x, y, 1e-10)[0]
                      - lml_and_gradient(kernel.clone_with_theta(down), x, y, 1e-10)[0])
        assert gradient[k] == pytest.approx(difference / (2 * step), rel=1e-5, abs=1e-5)


def test_other_kernels_take_scikit_learns_route():
    x, y = _data()
    isotropic = ConstantKernel(1.0) * RBF(1.0) + WhiteKernel(1e-3)
    assert shared_kernel(_kernel()) and not shared_kernel(isotropic)
    ours = SharedKernelRegressor(isotropic).fit(x, y)
    theirs = GaussianProcessRegressor(isotropic).fit(x, y)
    np.testing.assert_array_equal(ours.kernel_.theta, theirs.kernel_.theta)


def test_the_fit_reaches_scikit_learns_optimum():
    x, y = _data(n=80)
    inputs = [InputBound(f"x{k}", -1.0, 1.0) for k in range(D)]
    columns = ["a", "b", "c"]
    settings = {"max_train": 1000, "restarts": 0, "noise_level": 1e-3}

    class ScikitLearnGP(GaussianProcessSurrogate):
        regressor_class = GaussianProcessRegressor

    fits = {}
    for cls in (GaussianProcessSurrogate, ScikitLearnGP):
        surrogate = cls(inputs, columns, settings, seed=1)
        surrogate.fit(pd.DataFrame(x, columns=[p.name for p in inputs]),
                      pd.DataFrame(y, columns=columns))
        fits[cls] = surrogate
    ours, theirs = fits[GaussianProcessSurrogate], fits[ScikitLearnGP]
    assert isinstance(ours.regressor, SharedKernelRegressor)
    assert ours.info["log_marginal_likelihood"] == pytest.approx(
        theirs.info["log_marginal_likelihood"], rel=1e-7)
    grid = pd.DataFrame(np.random.default_rng(5).uniform(-1, 1, (50, D)),
                        columns=[p.name for p in inputs])
    np.testing.assert_allclose(ours.predict(grid), theirs.predict(grid), rtol=1e-4, atol=1e-6)

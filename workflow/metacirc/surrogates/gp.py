"""Gaussian-process surrogate (scikit-learn): one exact GP shared by all outputs of a model.

Kernel: ``ConstantKernel * RBF`` with one length scale per input (anisotropic) plus a
``WhiteKernel`` nugget, on inputs scaled to [-1, 1] by their bounds (the scaling every
method shares; length scales start at 2, the width of that box) and outputs standardised
(z-score, each column by its own mean and standard deviation on the training set). The
kernel hyperparameters maximise the log-marginal likelihood summed over the outputs, from
the initial values and ``restarts`` more starts drawn from the seed. One kernel for every
output: on Model 2 it reached Q² 0.9952 at 1,000 points in 21 s, where one GP per output
cost 5 times as much for little gain.

:meth:`~metacirc.surrogates.base.Surrogate.predict` gives the posterior mean and
:meth:`~metacirc.surrogates.base.Surrogate.predict_std` the posterior standard deviation
(nugget included), both in physical units: the standard deviation of the standardised
output times the output's training standard deviation.

Hyperparameter fit: scikit-learn's optimiser (L-BFGS-B on the log-marginal likelihood),
with the likelihood's gradient for this kernel computed by :func:`lml_and_gradient` instead
of scikit-learn's generic route, which forms the ``(n, n, d + 2)`` array of every
hyperparameter's kernel derivative and an ``(n, n, outputs)`` array and contracts them (0.9
CPU s per evaluation at n = 1,000, d = 18, 12 outputs: most of the fit). The same
derivative comes from the ``(n, n)`` matrix ``(ααᵀ − m K⁻¹) ⊙ K_signal`` and one product
with the inputs. The likelihood itself is computed as scikit-learn does (the same bits);
the gradient agrees to rounding (1e-14 relative; ``tests/test_gp_gradient.py`` checks
1e-9), so the optimiser takes the same steps up to rounding: on the default study's sweeps
the same number of evaluations, log-likelihoods equal to 1e-10 relative and the same Q²
and p99 errors to six digits, at 3-9 times less CPU (``benchmarks/bench_stages.py``).

An exact GP costs O(n³) time and O(n²) memory. ``max_train`` is the largest training set
the method accepts: the training-size sweep skips the sizes above it, and :meth:`fit` with
more rows raises :class:`~metacirc.surrogates.base.SurrogateInputError` (so a caller that
wants a GP on a larger set must subsample it first).
"""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import cho_solve, cholesky, lapack
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Kernel, Product, Sum, WhiteKernel

from metacirc.io import atomic_path
from metacirc.surrogates.base import Surrogate, SurrogateInputError
from metacirc.surrogates.files import reading
from metacirc.surrogates.threads import limit_threads

STATE_FILE = "gaussian_process.pkl"

#: hyperparameter bounds on the scaled problem (inputs in [-1, 1], outputs of unit variance)
CONSTANT_BOUNDS = (1e-3, 1e3)
LENGTH_SCALE_BOUNDS = (2e-2, 2e3)
#: initial length scale of every input: the width of the scaled input box
LENGTH_SCALE_START = 2.0
NOISE_BOUNDS = (1e-10, 1e-1)


def shared_kernel(kernel: Kernel) -> bool:
    """Whether ``kernel`` is this module's ``Constant × RBF + White`` with one length scale
    per input and no fixed hyperparameter (the kernel :func:`lml_and_gradient` handles)."""
    return (
        isinstance(kernel, Sum)
        and isinstance(kernel.k1, Product)
        and isinstance(kernel.k1.k1, ConstantKernel)
        and isinstance(kernel.k1.k2, RBF)
        and isinstance(kernel.k2, WhiteKernel)
        and np.ndim(kernel.k1.k2.length_scale) == 1
        and not any(h.fixed for h in kernel.hyperparameters)
    )


def lml_and_gradient(
    kernel: Kernel, x: np.ndarray, y: np.ndarray, jitter: float
) -> tuple[float, np.ndarray]:
    """Log-marginal likelihood of ``y`` ``(n, m)`` (or ``(n,)``) at inputs ``x`` ``(n, d)``
    summed over the outputs, and its gradient with respect to ``kernel.theta``
    (``[log c, log ℓ_1 .. log ℓ_d, log s]``), for a :func:`shared_kernel`.

    ``jitter``: the regressor's ``alpha``, added to the diagonal. The likelihood is
    scikit-learn's ``log_marginal_likelihood`` step by step (the same numbers); the
    gradient ``½ tr((ααᵀ − m K⁻¹) ∂K/∂θ)`` is formed from ``M = (ααᵀ − m K⁻¹) ⊙ c R``:
    ``½ ΣM`` for ``log c``, ``½ s tr(ααᵀ − m K⁻¹)`` for ``log s`` and, with
    ``z = (x − mean x)/ℓ``, ``½ Σ_ij M_ij (z_ik − z_jk)²`` = ``½ (r + c)·z_k² − z_k·(M z)_k``
    (``r``, ``c`` the row and column sums of ``M``) for ``log ℓ_k``. A kernel matrix that
    is not positive definite gives ``(-inf, zeros)``, as in scikit-learn.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    n, m = y.shape
    signal = kernel.k1(x)  # c·R, as Sum.__call__ forms it before adding the white term
    K = signal + kernel.k2(x)
    K[np.diag_indices_from(K)] += jitter
    try:
        L = cholesky(K, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return -np.inf, np.zeros_like(kernel.theta)
    weights = cho_solve((L, True), y, check_finite=False)
    per_output = -0.5 * np.einsum("ik,ik->k", y, weights)
    per_output -= np.log(np.diag(L)).sum()
    per_output -= n / 2 * np.log(2 * np.pi)
    lml = per_output.sum(axis=-1)
    inner = weights @ weights.T
    inner -= m * _inverse_from_cholesky(L)
    M = inner * signal
    z = (x - x.mean(axis=0)) / np.asarray(kernel.k1.k2.length_scale, dtype=float)
    sums = 0.5 * (M.sum(axis=1) + M.sum(axis=0))
    length = sums @ (z * z) - np.einsum("ik,ik->k", z, M @ z)
    noise = 0.5 * kernel.k2.noise_level * np.trace(inner)
    return lml, np.concatenate([[0.5 * M.sum()], length, [noise]])


def _inverse_from_cholesky(L: np.ndarray) -> np.ndarray:
    """``K⁻¹`` from the lower Cholesky factor ``L`` of ``K`` (LAPACK ``potri``: a third of
    the work of solving against the identity)."""
    inverse, info = lapack.dpotri(L, lower=1)
    if info != 0:
        return cho_solve((L, True), np.eye(len(L)), check_finite=False)
    lower = np.tril(inverse)
    return lower + np.tril(lower, -1).T


class SharedKernelRegressor(GaussianProcessRegressor):
    """scikit-learn's GP regressor, its likelihood gradient by :func:`lml_and_gradient`
    for a :func:`shared_kernel` (any other kernel: scikit-learn's own)."""

    def log_marginal_likelihood(
        self, theta: np.ndarray | None = None, eval_gradient: bool = False,
        clone_kernel: bool = True,
    ) -> float | tuple[float, np.ndarray]:
        """See ``GaussianProcessRegressor.log_marginal_likelihood``."""
        if not eval_gradient or theta is None or not shared_kernel(self.kernel_) \
                or np.ndim(self.alpha) != 0:
            return super().log_marginal_likelihood(theta, eval_gradient, clone_kernel)
        if clone_kernel:
            kernel = self.kernel_.clone_with_theta(theta)
        else:
            kernel = self.kernel_
            kernel.theta = theta
        return lml_and_gradient(kernel, self.X_train_, self.y_train_, float(self.alpha))


class GaussianProcessSurrogate(Surrogate):
    """Exact GP regression with one anisotropic RBF kernel shared by all outputs.

    Settings: ``max_train`` (largest number of training rows accepted; ``None``: no cap),
    ``restarts`` (optimiser restarts after the first start), ``noise_level`` (initial
    nugget variance, in standardised output units). ``info`` records the fitted ``kernel``
    (as text), its ``log_marginal_likelihood``, the fitted ``noise_level`` and whether
    every optimiser run ``converged``.
    """

    method: ClassVar[str] = "gp"
    has_std: ClassVar[bool] = True
    #: the regressor class fitted (scikit-learn's, with the fast likelihood gradient)
    regressor_class: ClassVar[type[GaussianProcessRegressor]] = SharedKernelRegressor

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.regressor: GaussianProcessRegressor | None = None
        self._y_mean = np.zeros(len(self.output_names))
        self._y_scale = np.ones(len(self.output_names))

    def _fit(self, x: np.ndarray, y: np.ndarray) -> None:
        max_train, restarts, noise_level = self._checked_settings()
        if max_train is not None and len(x) > max_train:
            raise SurrogateInputError(
                f"gp: {len(x)} training rows exceed the setting max_train = {max_train} "
                f"(an exact GP costs O(n^3)); fit at most {max_train} rows or raise max_train"
            )
        limit_threads(self.threads)
        self._y_mean = y.mean(axis=0)
        scale = y.std(axis=0)
        self._y_scale = np.where(scale > 0.0, scale, 1.0)
        d = len(self.inputs)
        kernel = ConstantKernel(1.0, CONSTANT_BOUNDS) * RBF(
            length_scale=np.full(d, LENGTH_SCALE_START), length_scale_bounds=LENGTH_SCALE_BOUNDS
        ) + WhiteKernel(noise_level, NOISE_BOUNDS)
        self.regressor = self.regressor_class(
            kernel,
            n_restarts_optimizer=restarts,
            normalize_y=False,
            random_state=self.seed % 2**32,
        )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            self.regressor.fit(self._scaled(x), (y - self._y_mean) / self._y_scale)
        fitted = self.regressor.kernel_
        self.info = {
            "kernel": str(fitted),
            "log_marginal_likelihood": float(self.regressor.log_marginal_likelihood_value_),
            "noise_level": float(fitted.k2.noise_level),
            "converged": not any(issubclass(w.category, ConvergenceWarning) for w in caught),
        }

    def _predict(self, x: np.ndarray) -> np.ndarray:
        mean = self._ready_regressor().predict(self._scaled(x))
        return mean.reshape(len(x), -1) * self._y_scale + self._y_mean

    def _predict_std(self, x: np.ndarray) -> np.ndarray:
        _, std = self._ready_regressor().predict(self._scaled(x), return_std=True)
        std = std.reshape(len(x), -1)  # one column when sklearn returns the shared std
        return np.broadcast_to(std, (len(x), len(self.output_names))) * self._y_scale

    def _save_state(self, directory: Path) -> None:
        state = {"regressor": self.regressor, "y_mean": self._y_mean, "y_scale": self._y_scale}
        with atomic_path(directory / STATE_FILE) as tmp, open(tmp, "wb") as handle:
            pickle.dump(state, handle, protocol=pickle.HIGHEST_PROTOCOL)

    def _load_state(self, directory: Path) -> None:
        with reading(directory / STATE_FILE), open(directory / STATE_FILE, "rb") as handle:
            state = pickle.load(handle)  # our own file, written by _save_state
            self.regressor = state["regressor"]
            self._y_mean = state["y_mean"]
            self._y_scale = state["y_scale"]

    def _scaled(self, x: np.ndarray) -> np.ndarray:
        """Inputs mapped from their bounds to [-1, 1] (the shared input scaler)."""
        return self.input_scaler.transform(x)

    def _ready_regressor(self) -> GaussianProcessRegressor:
        if self.regressor is None:
            raise RuntimeError("gp: the surrogate has not been fitted")
        return self.regressor

    def _checked_settings(self) -> tuple[int | None, int, float]:
        """``max_train``, ``restarts`` and ``noise_level``, checked; errors name the setting."""
        s = self.settings
        missing = [key for key in ("max_train", "restarts", "noise_level") if key not in s]
        if missing:
            raise SurrogateInputError(f"gp: missing setting(s) {missing}")
        max_train = None if s["max_train"] is None else int(s["max_train"])
        if max_train is not None and max_train < 2:
            raise SurrogateInputError(
                f"gp: max_train must be at least 2 or null, got {s['max_train']}"
            )
        restarts = int(s["restarts"])
        if restarts < 0:
            raise SurrogateInputError(f"gp: restarts must be >= 0, got {s['restarts']}")
        noise_level = float(s["noise_level"])
        low, high = NOISE_BOUNDS
        if not low <= noise_level <= high:
            raise SurrogateInputError(
                f"gp: noise_level must be in [{low:g}, {high:g}], got {s['noise_level']}"
            )
        return max_train, restarts, noise_level

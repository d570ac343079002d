"""Bayesian posterior of a patient's inputs from measured outputs, through a metamodel.

Prior: independent uniform on each estimated input's bounds (inputs not estimated held at
fixed values). Likelihood of the measurements ``v_k`` with half-widths ``h_k = e_k·v_k``
(the paper's relative errors ``e_k``), at predicted outputs ``ŷ_k(x)``:

* ``gaussian``: independent normal errors of standard deviation ``σ_k = sqrt(h_k² + s_k(x)²)``,
  ``s_k(x)`` the emulator's own predictive standard deviation (0 for a single network), so
  ``log L = −Σ_k [ (ŷ_k − v_k)²/(2σ_k²) + log σ_k ]`` (constants dropped);
* ``uniform`` (the paper's assumption): ``log L = 0`` where ``|ŷ_k − v_k| ≤ h_k`` for every
  ``k``, ``−∞`` elsewhere (the emulator's variance widens the half-width in quadrature).

Sampled by emcee's ensemble sampler (``vectorize=True``: the log-probability of all walkers
is one batch through the network) in logit coordinates ``z = logit((x − X1)/(X2 − X1))``,
where the uniform prior is the smooth logistic density and inputs the data leave to the
prior mix without hitting the bounds' walls; walkers start at an approximate posterior
sample or in a small ball around the maximum a posteriori estimate; diagnostics by ArviZ
(rank-normalised split R-hat and bulk/tail ESS, every walker taken as a chain). Units: the
columns' own.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: emcee move sets of :func:`sample_posterior`.
MOVES = ("de", "stretch")
#: Share of the DE snooker among the ``de`` moves (the rest plain differential evolution).
SNOOKER_SHARE = 0.2
#: Likelihood forms of :func:`log_likelihood`.
LIKELIHOODS = ("gaussian", "uniform")
#: Columns of :func:`diagnostics_table`, in order.
DIAGNOSTIC_COLUMNS = ("parameter", "mean", "sd", "hdi_3%", "hdi_97%", "r_hat", "ess_bulk",
                      "ess_tail", "converged")

#: Predicted outputs ``(B, m)`` and their emulator standard deviations ``(B, m)`` (zeros for
#: a single network) of a ``(B, d)`` batch of physical inputs.
Predictor = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class PosteriorResult:
    """Chains and their diagnostics.

    ``chain`` ``(steps, walkers, d_est)``: every step after burn-in (physical units);
    ``log_prob`` ``(steps, walkers)``; ``draws`` ``(n, d_est)``: thinned draws pooled over
    walkers; ``acceptance`` ``(walkers,)``; ``seconds``: the sampler's wall time;
    ``autocorrelation`` ``(d_est,)``: emcee's integrated autocorrelation time (steps; NaN
    where the chain is too short to estimate it); ``names``: the estimated inputs.
    """

    chain: np.ndarray
    log_prob: np.ndarray
    draws: np.ndarray
    acceptance: np.ndarray
    seconds: float
    autocorrelation: np.ndarray
    names: list[str]
    map_estimate: np.ndarray


def log_likelihood(
    predicted: np.ndarray, emulator_std: np.ndarray, measured: np.ndarray,
    half_width: np.ndarray, form: str = "gaussian",
) -> np.ndarray:
    """Log-likelihood ``(B,)`` of the measurements at ``B`` predictions (module docstring).

    ``predicted``, ``emulator_std`` ``(B, m)``; ``measured``, ``half_width`` ``(m,)`` (the
    half-widths positive).
    """
    if form not in LIKELIHOODS:
        raise ValueError(f"config field posterior.likelihood: {form!r} is not one of "
                         f"{list(LIKELIHOODS)}")
    width = np.sqrt(np.square(half_width)[None, :] + np.square(emulator_std))
    residual = (np.asarray(predicted, float) - measured[None, :]) / width
    if form == "gaussian":
        return -0.5 * np.sum(residual**2, axis=1) - np.sum(np.log(width), axis=1)
    inside = np.all(np.abs(residual) <= 1.0, axis=1)
    return np.where(inside, 0.0, -np.inf)


def log_posterior_function(
    predict: Predictor, measured: np.ndarray, half_width: np.ndarray, lower: np.ndarray,
    upper: np.ndarray, estimate: np.ndarray, fixed: np.ndarray, form: str = "gaussian",
) -> Callable[[np.ndarray], np.ndarray]:
    """The log-posterior of a ``(walkers, d_est)`` batch of estimated inputs (emcee's
    vectorised ``log_prob_fn``): uniform prior on the bounds, :func:`log_likelihood`.

    ``lower``, ``upper``, ``estimate`` (mask), ``fixed`` (values of the inputs not estimated,
    others ignored) are ``(d,)`` over all the predictor's inputs.
    """
    index = np.flatnonzero(estimate)
    low, high = lower[index], upper[index]

    def log_prob(theta: np.ndarray) -> np.ndarray:
        theta = np.atleast_2d(theta)
        inside = np.all((theta >= low) & (theta <= high), axis=1)
        result = np.full(theta.shape[0], -np.inf)
        if inside.any():
            x = np.tile(fixed, (int(inside.sum()), 1))
            x[:, index] = theta[inside]
            mean, std = predict(x)
            result[inside] = log_likelihood(mean, std, measured, half_width, form)
        return result

    return log_prob


def snooker_proposal(s: np.ndarray, z: np.ndarray, z1: np.ndarray, z2: np.ndarray,
                     gammas: float) -> tuple[np.ndarray, np.ndarray]:
    """emcee's DE snooker proposal of walkers ``s`` ``(n, d)`` from their anchors ``z`` and
    pairs ``z1``, ``z2`` ``(n, d)`` (one walker of each complementary group, in random
    order), and the log Metropolis factor of each, as ``emcee.moves.DESnookerMove`` computes
    them one walker at a time (its scaling of ``u`` included)."""
    delta = s - z
    norm = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    u = delta / np.sqrt(norm)[:, None]
    step = np.einsum("ij,ij->i", u, z1) - np.einsum("ij,ij->i", u, z2)
    q = s + u * (gammas * step)[:, None]
    moved = q - z
    metropolis = np.log(np.sqrt(np.einsum("ij,ij->i", moved, moved))) - np.log(norm)
    return q, 0.5 * (s.shape[1] - 1.0) * metropolis


def _batched_snooker_move(gammas: float = 1.7):  # -> emcee.moves.DESnookerMove
    """emcee's DE snooker move with the proposals of all walkers drawn and computed at
    once (:func:`snooker_proposal`) instead of in a Python loop over the walkers: the same
    proposal distribution, drawn in another order from the sampler's random state."""
    import emcee

    class BatchedSnookerMove(emcee.moves.DESnookerMove):
        def get_proposal(self, s, c, random):
            n = len(s)
            picked = np.stack([group[random.randint(len(group), size=n)] for group in c[:3]],
                              axis=1)  # (n, 3, d): one walker of each other group
            order = np.argsort(random.random_sample((n, 3)), axis=1)  # shuffled per walker
            z, z1, z2 = np.moveaxis(picked[np.arange(n)[:, None], order], 1, 0)
            return snooker_proposal(s, z, z1, z2, self.gammas)

    return BatchedSnookerMove(gammas)


def sample_posterior(
    log_prob: Callable[[np.ndarray], np.ndarray],
    start: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    names: Sequence[str],
    *,
    walkers: int = 32,
    steps: int = 3000,
    burn_in: int = 1000,
    thin: int = 10,
    ball: float = 1e-3,
    seed: int = 0,
    start_draws: np.ndarray | None = None,
    moves: str = "de",
) -> PosteriorResult:
    """Run emcee's ensemble sampler from a ball around ``start`` ``(d_est,)``.

    ``lower``, ``upper`` ``(d_est,)``: the bounds of the sampled inputs; the ball's radius
    is ``ball`` of each range, clipped inside the bounds. ``walkers`` >= 2·d_est (emcee's
    rule); ``burn_in`` steps are dropped, the rest kept (``chain``) and every ``thin``-th
    pooled into ``draws``. ``start_draws`` ``(n, d_est)``: an approximate posterior sample
    (the two-step Monte Carlo's estimates) to start the walkers from instead (rows drawn
    without replacement where it has enough, those outside the bounds clipped inside), which
    shortens the burn-in. ``moves``: ``stretch`` (emcee's default) or ``de`` (80 %
    differential evolution, 20 % DE snooker: shorter autocorrelation on curved ridges; the
    snooker's proposals batched over the walkers, :func:`snooker_proposal`).
    Seeded: emcee draws from a NumPy ``RandomState`` set from ``seed``.
    """
    import emcee

    d = len(names)
    start = np.asarray(start, float).reshape(-1)
    if start.shape != (d,):
        raise ValueError(f"start must hold {d} values (one per name), got {start.shape}")
    if walkers < 2 * d:
        raise ValueError(f"config field posterior.walkers: {walkers} is below 2 x {d} "
                         "(twice the sampled inputs, emcee's minimum)")
    if not 0 <= burn_in < steps:
        raise ValueError(f"config field posterior.burn_in: {burn_in} must be in [0, steps = "
                         f"{steps})")
    if thin < 1:
        raise ValueError(f"config field posterior.thin: {thin} must be >= 1")
    rng = np.random.default_rng(seed)
    width = np.asarray(upper, float) - np.asarray(lower, float)
    if moves not in MOVES:
        raise ValueError(f"config field posterior.moves: {moves!r} is not one of {list(MOVES)}")
    if start_draws is not None and len(start_draws) >= 1:
        pool = np.asarray(start_draws, float)
        rows = rng.choice(len(pool), size=walkers, replace=len(pool) < walkers)
        initial = pool[rows] + ball * width * rng.normal(size=(walkers, d))
    else:
        initial = start + ball * width * rng.normal(size=(walkers, d))
    initial = np.clip(initial, lower + 1e-6 * width, upper - 1e-6 * width)
    if not np.isfinite(log_prob(initial)).all():
        raise ValueError("posterior: the log-probability is -inf at the starting walkers (the "
                         "maximum a posteriori estimate fits no measurement within its errors; "
                         "a uniform likelihood needs a start inside the data's box)")
    chosen = ([(emcee.moves.DEMove(), 1.0 - SNOOKER_SHARE),
               (_batched_snooker_move(), SNOOKER_SHARE)]
              if moves == "de" else emcee.moves.StretchMove())
    low = np.asarray(lower, float)

    def to_physical(z: np.ndarray) -> np.ndarray:
        return low + width / (1.0 + np.exp(-z))

    def log_prob_logit(z: np.ndarray) -> np.ndarray:
        # uniform prior in x is the logistic density in z: log σ(z) + log(1 − σ(z))
        jacobian = -np.sum(np.logaddexp(0.0, -z) + np.logaddexp(0.0, z), axis=1)
        return log_prob(to_physical(z)) + jacobian

    u0 = np.clip((initial - low) / width, 1e-6, 1 - 1e-6)
    sampler = emcee.EnsembleSampler(walkers, d, log_prob_logit, vectorize=True, moves=chosen)
    sampler.random_state = np.random.RandomState(int(seed) % 2**32).get_state()
    started = time.perf_counter()
    sampler.run_mcmc(np.log(u0) - np.log1p(-u0), steps, progress=False)
    seconds = time.perf_counter() - started
    chain = to_physical(sampler.get_chain(discard=burn_in))
    with warnings.catch_warnings():  # quiet: a short chain warns instead of raising
        warnings.simplefilter("ignore")
        tau = sampler.get_autocorr_time(discard=burn_in, quiet=True)
    return PosteriorResult(
        chain=chain,
        log_prob=sampler.get_log_prob(discard=burn_in),
        draws=to_physical(sampler.get_chain(discard=burn_in, thin=thin, flat=True)),
        acceptance=np.asarray(sampler.acceptance_fraction),
        seconds=seconds,
        autocorrelation=np.asarray(tau, float),
        names=list(names),
        map_estimate=start,
    )


def diagnostics_table(chain: np.ndarray, names: Sequence[str], r_hat_max: float = 1.01,
                      ess_min: float = 400.0) -> pd.DataFrame:
    """ArviZ's summary of a ``(steps, walkers, d)`` chain, one row per parameter.

    Columns :data:`DIAGNOSTIC_COLUMNS`: posterior mean, sd and 94 % HDI (units of the
    parameter), rank-normalised split R-hat, bulk and tail effective sample sizes (every
    walker a chain), and ``converged``: ``r_hat <= r_hat_max`` and ``ess_bulk >= ess_min``.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    chain = np.asarray(chain, float)
    if chain.ndim != 3 or chain.shape[2] != len(names):
        raise ValueError(f"chain must be (steps, walkers, {len(names)}), got {chain.shape}")
    posterior = {name: np.swapaxes(chain[:, :, k], 0, 1) for k, name in enumerate(names)}
    data = az.from_dict(posterior=posterior)
    table = az.summary(data, kind="all", round_to="none").reset_index(names="parameter")
    table["converged"] = (table["r_hat"] <= r_hat_max) & (table["ess_bulk"] >= ess_min)
    return table[list(DIAGNOSTIC_COLUMNS)]

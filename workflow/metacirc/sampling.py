"""Designs over a model's sampled inputs: the runs a study spends on its 0D model.

Three schemes (``models.<entry>.design.scheme``):

- ``saltelli``: SALib's Saltelli scheme on a scrambled Sobol' sequence. With ``d`` sampled
  inputs and base size ``N`` (a power of two), ``N_s = (2d + 2)·N`` runs with second-order
  terms, or ``(d + 2)·N`` without. The design keeps SALib's row order in ``sample_id``,
  which the 0D Sobol' analysis needs to restore. The only scheme the 0D Sobol' indices can
  be computed from.
- ``sobol``: ``runs`` points of a scrambled Sobol' sequence (SciPy's ``qmc.Sobol``), scaled
  to the input box: space-filling at any size, best balanced at a power of two.
- ``lhs``: ``runs`` points of a Latin hypercube optimised for its centred discrepancy
  (SciPy's ``qmc.LatinHypercube(optimization="random-cd")``).

A training set of ``n`` random rows of a Saltelli design covers the box worse than ``n``
Sobol' points: the rows of one base-sample block share all coordinates but one.
The same functions draw a study entry's independent test set (``test_design``).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pandas as pd

from metacirc.parameters import ParameterSpace

#: The design schemes, in the order the config lists them (``adaptive``: waves of runs,
#: :mod:`metacirc.adaptive`).
SCHEMES = ("saltelli", "sobol", "lhs", "adaptive")
#: The schemes whose design is a plain point set of ``runs`` points.
POINT_SET_SCHEMES = ("sobol", "lhs")


def design_size(n_inputs: int, base_samples: int, second_order: bool) -> int:
    """Number of model runs ``N_s`` of a Saltelli design."""
    return (2 * n_inputs + 2 if second_order else n_inputs + 2) * base_samples


def design_runs(scheme: str, n_inputs: int, base_samples: int, second_order: bool,
                runs: int | None) -> int:
    """Number of 0D runs of a design of ``scheme`` (``runs`` for a point-set scheme)."""
    if scheme == "saltelli":
        return design_size(n_inputs, base_samples, second_order)
    if scheme in (*POINT_SET_SCHEMES, "adaptive"):
        if runs is None:
            raise ValueError(f"a {scheme!r} design needs its number of runs")
        return int(runs)
    raise ValueError(f"unknown design scheme {scheme!r}; allowed schemes are {list(SCHEMES)}")


def point_set_design(space: ParameterSpace, scheme: str, runs: int, seed: int) -> pd.DataFrame:
    """``runs`` space-filling points over ``space.sampled_inputs`` (``sobol`` or ``lhs``):
    ``sample_id`` plus one column per input, in the inputs' own units.

    Seeded: the same ``seed`` gives the same design bit for bit.
    """
    if scheme not in POINT_SET_SCHEMES:
        raise ValueError(
            f"point-set design scheme must be one of {list(POINT_SET_SCHEMES)}, got {scheme!r}"
        )
    if runs < 2:
        raise ValueError(f"a {scheme!r} design needs at least 2 runs, got {runs}")
    # SciPy's stats and SALib take about 2 s of CPU to import: only the jobs that draw a
    # design pay it, not every job that reads a design's size from this module
    from scipy.stats import qmc

    problem = space.salib_problem()
    d = problem["num_vars"]
    if scheme == "sobol":
        engine = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed))
    else:
        engine = qmc.LatinHypercube(d, optimization="random-cd", rng=np.random.default_rng(seed))
    with warnings.catch_warnings():
        # a Sobol' sample of a size other than a power of two loses its balance: the
        # design's metadata says so (``balanced``) instead of a warning in every log
        warnings.filterwarnings("ignore", message="The balance properties of Sobol")
        unit = engine.random(runs)
    bounds = np.asarray(problem["bounds"], dtype=float)
    values = qmc.scale(unit, bounds[:, 0], bounds[:, 1])
    table = pd.DataFrame(values, columns=problem["names"])
    table.insert(0, "sample_id", np.arange(len(table), dtype=np.int64))
    return table


def study_design(space: ParameterSpace, scheme: str, base_samples: int, second_order: bool,
                 runs: int | None, seed: int) -> pd.DataFrame:
    """The design of one study entry by its ``scheme`` (see the module's docstring)."""
    if scheme == "saltelli":
        return saltelli_design(space, base_samples, second_order, seed)
    return point_set_design(space, scheme, design_runs(scheme, 0, 0, False, runs), seed)


def saltelli_design(
    space: ParameterSpace, base_samples: int, second_order: bool, seed: int
) -> pd.DataFrame:
    """The Saltelli design over ``space.sampled_inputs``: ``sample_id`` plus one column per input.

    ``base_samples`` must be a power of two (the Sobol' sequence's balance needs it).
    """
    if base_samples < 2 or base_samples & (base_samples - 1):
        raise ValueError(f"base_samples must be a power of two (2, 4, 8, ...), got {base_samples}")
    from SALib.sample import sobol  # see point_set_design

    problem = space.salib_problem()
    values = sobol.sample(problem, base_samples, calc_second_order=second_order, seed=seed)
    expected = design_size(problem["num_vars"], base_samples, second_order)
    if values.shape != (expected, problem["num_vars"]):
        raise RuntimeError(
            f"SALib returned a design of shape {values.shape}, "
            f"expected {(expected, problem['num_vars'])}"
        )
    table = pd.DataFrame(values, columns=problem["names"])
    table.insert(0, "sample_id", np.arange(len(table), dtype=np.int64))
    return table


SCHEME_DESCRIPTIONS = {
    "saltelli": "saltelli (SALib.sample.sobol, scrambled Sobol' sequence)",
    "sobol": "sobol (scipy.stats.qmc.Sobol, scrambled)",
    "lhs": "lhs (scipy.stats.qmc.LatinHypercube, optimization random-cd)",
    "adaptive": "adaptive (waves: a scrambled Sobol' wave 0, then GP-spread batches; "
                "metacirc.adaptive)",
}


def design_metadata(
    space: ParameterSpace, base_samples: int, second_order: bool, seed: int, variant: str | None,
    scheme: str = "saltelli", runs: int | None = None,
) -> dict[str, Any]:
    """What a reader of the design needs: the scheme, sizes, seed and fixed inputs."""
    d = len(space.sampled_inputs)
    if scheme == "saltelli":
        sizes: dict[str, Any] = {
            "second_order": second_order,
            "runs_formula": "(2d+2)N" if second_order else "(d+2)N",
            "n_inputs": d,
            "base_samples": base_samples,
            "runs": design_size(d, base_samples, second_order),
        }
    else:
        total = design_runs(scheme, d, base_samples, second_order, runs)
        sizes = {"n_inputs": d, "runs": total}
        if scheme == "sobol":  # a Sobol' sequence is balanced at a power of two
            sizes["balanced"] = total & (total - 1) == 0
    return {
        "model": space.name,
        "variant": variant,
        "scheme": SCHEME_DESCRIPTIONS[scheme],
        "scheme_name": scheme,
        **sizes,
        "seed": seed,
        "sampled_inputs": [p.name for p in space.sampled_inputs],
        "fixed_inputs": {p.name: p.default for p in space.inputs if not p.sampled},
        "options": space.options,
        "parameter_space": space.source,
    }

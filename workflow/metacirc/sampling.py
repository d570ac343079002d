"""Saltelli designs over a model's sampled inputs (SALib's Sobol'-sequence scheme).

With ``d`` sampled inputs and base size ``N`` (a power of two), SALib's
``sobol.sample`` gives ``N_s = (2d + 2)·N`` runs with second-order terms, or
``(d + 2)·N`` without. The design keeps SALib's row order in ``sample_id``, which the
Sobol' analysis needs to restore.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from SALib.sample import sobol

from metacirc.parameters import ParameterSpace


def design_size(n_inputs: int, base_samples: int, second_order: bool) -> int:
    """Number of model runs ``N_s`` of a Saltelli design."""
    return (2 * n_inputs + 2 if second_order else n_inputs + 2) * base_samples


def saltelli_design(
    space: ParameterSpace, base_samples: int, second_order: bool, seed: int
) -> pd.DataFrame:
    """The Saltelli design over ``space.sampled_inputs``: ``sample_id`` plus one column per input.

    ``base_samples`` must be a power of two (the Sobol' sequence's balance needs it).
    """
    if base_samples < 2 or base_samples & (base_samples - 1):
        raise ValueError(f"base_samples must be a power of two (2, 4, 8, ...), got {base_samples}")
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


def design_metadata(
    space: ParameterSpace, base_samples: int, second_order: bool, seed: int, variant: str | None
) -> dict[str, Any]:
    """What a reader of the design needs: the scheme, sizes, seed and fixed inputs."""
    d = len(space.sampled_inputs)
    return {
        "model": space.name,
        "variant": variant,
        "scheme": "saltelli (SALib.sample.sobol, scrambled Sobol' sequence)",
        "second_order": second_order,
        "runs_formula": "(2d+2)N" if second_order else "(d+2)N",
        "n_inputs": d,
        "base_samples": base_samples,
        "runs": design_size(d, base_samples, second_order),
        "seed": seed,
        "sampled_inputs": [p.name for p in space.sampled_inputs],
        "fixed_inputs": {p.name: p.default for p in space.inputs if not p.sampled},
        "options": space.options,
        "parameter_space": space.source,
    }

"""Saltelli designs: sizes, bounds, seeded reproducibility."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from metacirc.parameters import parse_parameter_space
from metacirc.sampling import design_metadata, design_size, saltelli_design

SPACE = parse_parameter_space(
    {
        "name": "toy",
        "inputs": [
            {
                "name": f"x{k}",
                "unit": "1",
                "low": k,
                "high": k + 1.0 + k,
                "default": k + 0.5,
                "description": "an input",
            }
            for k in range(3)
        ]
        + [
            {
                "name": "fixed",
                "unit": "1",
                "low": 0,
                "high": 1,
                "default": 0.5,
                "description": "not sampled",
                "sampled": False,
            }
        ],
        "outputs": [{"name": "y", "unit": "1", "description": "an output"}],
    },
    "toy.yaml",
)


@pytest.mark.parametrize(("second_order", "factor"), [(True, 2 * 3 + 2), (False, 3 + 2)])
def test_design_size_and_bounds(second_order, factor):
    design = saltelli_design(SPACE, 16, second_order, seed=3)
    assert len(design) == factor * 16 == design_size(3, 16, second_order)
    assert list(design.columns) == ["sample_id", "x0", "x1", "x2"]
    np.testing.assert_array_equal(design["sample_id"], np.arange(len(design)))
    for p in SPACE.sampled_inputs:
        assert design[p.name].between(p.low, p.high).all()


def test_same_seed_same_design_other_seed_other_design():
    a = saltelli_design(SPACE, 32, True, seed=11)
    b = saltelli_design(SPACE, 32, True, seed=11)
    c = saltelli_design(SPACE, 32, True, seed=12)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert not np.allclose(a[["x0", "x1", "x2"]], c[["x0", "x1", "x2"]])


def test_base_samples_must_be_a_power_of_two():
    with pytest.raises(ValueError, match="power of two"):
        saltelli_design(SPACE, 24, True, seed=1)


def test_metadata_says_which_scheme():
    meta = design_metadata(SPACE, 16, False, 5, None)
    assert meta["runs_formula"] == "(d+2)N" and meta["runs"] == 80
    assert meta["fixed_inputs"] == {"fixed": 0.5}

"""Every registered model keeps the shared contract of ``Model.simulate``.

The same checks run on each model: defaults simulate to ``ok`` with finite outputs in the
declared columns; a NaN or out-of-bounds input gives ``invalid_input`` naming the input;
an unknown column is an error naming it; and a sample's result does not depend on the
other samples of its batch.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from metacirc.models import REGISTRY, load_model
from metacirc.models.base import INVALID_INPUT, OK, STATUSES
from metacirc.parameters import ParameterSpaceError
from metacirc.sampling import saltelli_design


@pytest.fixture(scope="module", params=sorted(REGISTRY))
def model(request):
    return load_model(request.param)


def _defaults(model, n: int = 1) -> pd.DataFrame:
    return pd.DataFrame({p.name: [p.default] * n for p in model.sampled_inputs})


def test_defaults_simulate_to_ok_with_finite_outputs(model):
    table = model.simulate(_defaults(model))
    assert table.loc[0, "status"] == OK, table.loc[0, "reason"]
    outputs = table[model.space.output_columns].to_numpy()
    assert np.isfinite(outputs).all()
    assert list(table.columns[: len(model.space.output_columns)]) == model.space.output_columns


def test_bad_values_get_a_status_naming_the_input(model):
    inputs = _defaults(model, 3)
    first, last = model.sampled_inputs[0], model.sampled_inputs[-1]
    inputs.loc[1, first.name] = np.nan
    inputs.loc[2, last.name] = last.high + abs(last.high) + 1.0
    table = model.simulate(inputs)
    assert list(table["status"]) == [OK, INVALID_INPUT, INVALID_INPUT]
    assert first.name in table.loc[1, "reason"] and last.name in table.loc[2, "reason"]
    assert str(last.high) in table.loc[2, "reason"]


def test_unknown_column_is_an_error_naming_it(model):
    inputs = _defaults(model).rename(columns={model.sampled_inputs[0].name: "typo"})
    with pytest.raises(ParameterSpaceError, match="typo"):
        model.simulate(inputs)


def test_statuses_are_known_and_results_independent_of_the_batch(model):
    design = saltelli_design(model.space, 4, False, seed=1).drop(columns="sample_id")
    batch = model.simulate(design)
    assert set(batch["status"]) <= set(STATUSES)
    assert (batch["status"] == OK).sum() >= len(batch) // 2, batch["reason"].unique()
    reversed_batch = model.simulate(design.iloc[::-1]).loc[design.index]
    alone = pd.concat([model.simulate(design.iloc[[k]]) for k in (0, len(design) - 1)])
    pd.testing.assert_frame_equal(reversed_batch, batch, check_exact=True)
    pd.testing.assert_frame_equal(alone, batch.iloc[[0, -1]], check_exact=True)


def test_failed_samples_carry_no_outputs(model):
    inputs = _defaults(model, 2)
    inputs.loc[1, model.sampled_inputs[0].name] = np.nan
    table = model.simulate(inputs)
    assert table.loc[1, model.space.output_columns].isna().all()


def test_numba_cache_is_keyed_on_the_model_sources(tmp_path):
    from metacirc.models import NUMBA_CACHE_DIR, source_digest
    from numba.core import config

    assert config.CACHE_DIR == NUMBA_CACHE_DIR
    if not os.environ.get("NUMBA_CACHE_DIR"):
        models = Path(load_model.__code__.co_filename).parent
        assert NUMBA_CACHE_DIR.endswith(source_digest(models))
    (tmp_path / "components").mkdir()
    component = tmp_path / "components" / "valves.py"
    component.write_text("def flow(dp): return dp\n")
    before = source_digest(tmp_path)
    component.write_text("def flow(dp): return 2 * dp\n")
    assert source_digest(tmp_path) != before

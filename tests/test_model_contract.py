"""Every built-in model keeps the shared contract of ``Model.simulate``, and a new one is
its module, its parameter-space file and one catalog line.

The same checks run on each model: defaults simulate to ``ok`` with finite outputs in the
declared columns; a NaN or out-of-bounds input gives ``invalid_input`` naming the input;
an unknown column is an error naming it; and a sample's result does not depend on the
other samples of its batch.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from metacirc.models import CATALOG, catalog, load_model
from metacirc.models.base import INVALID_INPUT, OK, STATUSES
from metacirc.parameters import ParameterSpaceError
from metacirc.sampling import saltelli_design
from metacirc.study.checks import check_models
from metacirc.study.entries import build_model, model_settings
from metacirc.study.schema import ConfigError, validate_config


@pytest.fixture(scope="module", params=sorted(CATALOG))
def model(request):
    return load_model(request.param)


def test_the_class_is_the_catalog_line_s(model):
    entry = CATALOG[model.name]
    assert entry.model_class() is type(model)
    assert type(model).variants == entry.variants
    assert model.variant == entry.variants[0]


def test_a_signal_s_declared_grid_is_the_one_the_model_samples(model):
    for signal in model.space.signal_outputs:
        times = model.space.signal_times(signal.name)
        if hasattr(model, "sample_times_s"):
            np.testing.assert_allclose(times, model.sample_times_s, rtol=0, atol=1e-9)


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
    from metacirc.models.jit import NUMBA_CACHE_DIR, source_digest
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



def test_compiled_models_are_cached_for_every_checkout_of_the_same_sources(tmp_path):
    """A second copy of the package (another path, newer files) loads the first copy's
    compiled code instead of compiling it again; an edited model source compiles anew."""
    import shutil
    import subprocess

    package = Path(load_model.__code__.co_filename).parents[1]
    call = ("import sys; from metacirc.models.components.valves import valve_flow as f; "
            "f(10.0, 2.0, -2.0, 2.0, 1.0); s = f.stats; "
            "print(len(s.cache_hits), len(s.cache_misses))")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")

    def run(copy: str) -> tuple[int, int]:
        out = subprocess.run([sys.executable, "-c", call], cwd=tmp_path, text=True, check=True,
                             capture_output=True, env={**env, "PYTHONPATH": str(tmp_path / copy)})
        hits, misses = out.stdout.split()
        return int(hits), int(misses)

    for copy in ("first", "second", "edited"):
        shutil.copytree(package, tmp_path / copy / "metacirc",
                        ignore=shutil.ignore_patterns("__pycache__"))
    assert run("first") == (0, 1)  # compiled and written to the cache
    assert run("second") == (1, 0)  # the same sources elsewhere: read from it
    with (tmp_path / "edited" / "metacirc" / "models" / "pah.py").open("a") as source:
        source.write("\n# edited\n")
    assert run("edited") == (0, 1)  # other sources: another cache folder


# -------------------------------------------------- a new built-in model: two files, one line

LUNG_MODULE = """
from metacirc.models.base import Model, SimulationResult, ok_status
from metacirc.models.catalog import variants_of


class LungModel(Model):
    name = "lung"
    variants = variants_of("lung")

    def _simulate(self, values):
        status, reason = ok_status(len(values["compliance"]))
        gain = self.options["gain"] * (2.0 if self.variant == "stiff" else 1.0)
        volume = gain * values["compliance"] * values["pressure"]
        return SimulationResult({"volume": volume}, status, reason)
"""

LUNG_SPACE = {
    "name": "lung",
    "inputs": [
        {"name": "compliance", "unit": "mL/mmHg", "low": 10.0, "high": 100.0, "default": 50.0,
         "description": "lung compliance"},
        {"name": "pressure", "unit": "mmHg", "low": 1.0, "high": 20.0, "default": 5.0,
         "description": "driving pressure", "sampled": False},
    ],
    "outputs": [{"name": "volume", "unit": "mL", "description": "tidal volume",
                 "range": [10.0, 4000.0]}],
    "options": {"gain": 1.0},
}


def _lung_problems(options):
    return [] if options["gain"] > 0 else [("gain", options["gain"], "a number > 0")]


@pytest.fixture
def lung(tmp_path, monkeypatch):
    """Model ``lung`` added as a new built-in model is: its module, its
    config/models/lung.yaml and its catalog line (no other file of the package edited)."""
    (tmp_path / "lung_model.py").write_text(LUNG_MODULE)
    shipped = tmp_path / "config" / "models"
    shipped.mkdir(parents=True)
    (shipped / "lung.yaml").write_text(yaml.safe_dump(LUNG_SPACE, sort_keys=False))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(catalog, "MODEL_CONFIG_DIR", shipped)  # where the shipped files are
    monkeypatch.setitem(CATALOG, "lung", catalog.BuiltIn(
        "lung_model:LungModel", ("relaxed", "stiff"), _lung_problems))
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    sys.modules.pop("lung_model", None)


def _study(models: dict) -> dict:
    return validate_config({"models": models, "morris": {"enabled": False}})


def test_a_new_built_in_model_is_two_files_and_one_catalog_line(lung):
    config = _study({"lung": {"variant": "stiff", "options": {"gain": 3.0}}})
    check_models(config)
    model = build_model(model_settings(config, "lung"))
    assert type(model).variants == ("relaxed", "stiff")
    table = model.simulate(pd.DataFrame({"compliance": [20.0, 40.0]}))
    assert list(table["status"]) == [OK, OK]
    assert list(table["volume"]) == [2 * 3.0 * 20.0 * 5.0, 2 * 3.0 * 40.0 * 5.0]
    assert load_model("lung").variant == "relaxed"
    # one model twice under its own keys, as for the shipped models
    check_models(_study({"lung": {}, "lung_stiff": {"model": "lung", "variant": "stiff"}}))


def test_a_new_built_in_model_gets_every_check(lung):
    own = dict(LUNG_SPACE, inputs=LUNG_SPACE["inputs"][:1])
    (lung / "my_lung.yaml").write_text(yaml.safe_dump(own))
    config = _study({
        "lung": {"variant": "during", "options": {"gain": -1.0, "gian": 2.0}},
        "lung_own": {"model": "lung", "space_file": "my_lung.yaml"},
    })
    with pytest.raises(ConfigError) as error:
        check_models(config)
    message = str(error.value)
    for part in (
        "config field models.lung.variant: model 'lung' has no variant 'during'; allowed "
        "variants are ['relaxed', 'stiff']",
        "config field models.lung.options: unknown key(s) ['gian']",
        "config field models.lung_own.space_file: my_lung.yaml: inputs do not fit the lung "
        "model: missing pressure",
    ):
        assert part in message, message
    with pytest.raises(ConfigError, match=r"config field models\.lung\.options\.gain: -1\.0 is "
                       r"not allowed; it must be a number > 0"):
        check_models(_study({"lung": {"options": {"gain": -1.0}}}))
    with pytest.raises(ConfigError, match=r"config field models\.x\.model: 'heart' is not one of "
                       r"\['perfusion', 'liver', 'pah', 'lung'\]"):
        _study({"x": {"model": "heart"}})

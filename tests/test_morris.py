"""Morris screening of the full PAH parameter set: design, failed runs, ranking, figure."""

from __future__ import annotations

import numpy as np
import pytest
from metacirc.analysis.morris import (
    COLUMNS,
    OVERALL,
    MorrisSettings,
    complete_trajectories,
    morris_design,
    morris_screening,
)
from metacirc.models import load_model
from metacirc.models.base import OK
from metacirc.plots.morris import plot_morris_ranking

FEW = ("pulmonary_vascular_resistance", "systemic_vascular_resistance",
       "ventricular_max_active_stress", "blood_volume")


def rank(table, output: str, parameter: str) -> int:
    row = table[(table["output"] == output) & (table["parameter"] == parameter)]
    assert len(row) == 1
    return int(row["rank"].iloc[0])


@pytest.fixture(scope="module")
def pre_screening():
    return morris_screening(load_model("pah", variant="pre"),
                            MorrisSettings(trajectories=6, seed=0))


@pytest.fixture(scope="module")
def post_screening():
    return morris_screening(load_model("pah"), MorrisSettings(trajectories=6, seed=0))


def test_design_covers_every_input_within_bounds():
    model = load_model("pah")
    problem, design = morris_design(model, MorrisSettings(trajectories=3, levels=4, seed=5))
    assert problem["names"] == model.space.input_names
    assert design.shape == (3 * (len(model.inputs) + 1), len(model.inputs))
    for p in model.inputs:
        assert design[p.name].between(p.low, p.high).all(), p.name
    # One parameter changes per step within a trajectory.
    steps = np.diff(design.to_numpy().reshape(3, len(model.inputs) + 1, -1), axis=1)
    assert ((steps != 0).sum(axis=2) == 1).all()
    _, again = morris_design(model, MorrisSettings(trajectories=3, levels=4, seed=5))
    np.testing.assert_array_equal(design.to_numpy(), again.to_numpy())


def test_table_holds_every_output_and_parameter(pre_screening):
    model = load_model("pah", variant="pre")
    table = pre_screening.table
    assert list(table.columns) == list(COLUMNS)
    outputs = [o.name for o in model.outputs] + [OVERALL]
    assert list(dict.fromkeys(table["output"])) == outputs
    for output in outputs:
        block = table[table["output"] == output]
        assert sorted(block["parameter"]) == sorted(model.space.input_names)
        assert block["rank"].min() == 1 and block["rank"].max() <= len(model.inputs)
        assert (block["mu_star_normalised"].between(0.0, 1.0)).all()
    scalar = table[table["output"] != OVERALL]
    assert (scalar["mu_star"] >= 0).all() and np.isfinite(scalar["mu_star"]).all()
    assert (scalar["mu_star"] + 1e-12 >= scalar["mu"].abs()).all()
    sampled = {p.name for p in model.sampled_inputs}
    assert set(table.loc[table["sampled"], "parameter"]) == sampled
    assert (table["trajectories"] == pre_screening.trajectories_used).all()


def test_ranking_is_physiological(pre_screening, post_screening):
    pre, post = pre_screening.table, post_screening.table
    # Before the shunt: PVR drives PA pressure, SVR aortic pressure, contractility the SV.
    assert rank(pre, "mean_pa_pressure", "pulmonary_vascular_resistance") <= 3
    assert rank(pre, "mean_aortic_pressure", "systemic_vascular_resistance") <= 3
    assert rank(pre, "rv_stroke_volume", "ventricular_max_active_stress") <= 3
    # The shunt geometry does nothing without a shunt, and matters with one.
    assert pre.loc[pre["parameter"] == "shunt_diameter", "mu_star"].max() == 0.0
    assert rank(post, "mean_shunt_gradient", "shunt_diameter") <= 5
    # With the shunt, the resistance balance sets the shunt flow and so Qp:Qs.
    assert {rank(post, "qp_qs_ratio", "pulmonary_vascular_resistance"),
            rank(post, "qp_qs_ratio", "systemic_vascular_resistance")} == {1, 2}
    # Blood density only enters the shunt's convective loss: last or nearly so overall.
    assert rank(post, OVERALL, "blood_density") > len(load_model("pah").inputs) - 10


def test_trajectories_with_failed_runs_are_dropped():
    """A cap on the beats makes the slower runs fail; their trajectories are dropped."""
    settings = MorrisSettings(trajectories=8, seed=0, parameters=FEW)
    result = None
    for max_cycles in range(3, 16):  # the first cap at which some, not all, runs fail
        model = load_model("pah", options={"solver": {"max_cycles": max_cycles,
                                                      "max_steps_per_cycle": 600}})
        try:
            candidate = morris_screening(model, settings)
        except ValueError:
            continue
        if candidate.trajectories_used < candidate.trajectories_total:
            result = candidate
            break
    assert result is not None, "no beat cap gave a partly failed design"
    size = len(FEW) + 1
    complete = complete_trajectories(result.design["status"].to_numpy(), size)
    assert result.trajectories_total == 8
    assert 2 <= result.trajectories_used == int(complete.sum()) < result.trajectories_total
    failed = result.design["status"] != OK
    assert sum(result.dropped_reasons.values()) == int(failed.sum())
    assert sorted(set(result.table["parameter"])) == sorted(FEW)
    assert np.isfinite(result.table["mu_star_normalised"]).all()


def test_too_few_complete_trajectories_is_an_error():
    model = load_model("pah", options={"solver": {"max_cycles": 2, "max_steps_per_cycle": 600}})
    with pytest.raises(ValueError, match="at least 2 are needed"):
        morris_screening(model, MorrisSettings(trajectories=2, seed=0, parameters=FEW[:2]))


def test_complete_trajectories_mask():
    status = np.array([OK, OK, OK, OK, "non_finite", OK, OK, OK, OK])
    np.testing.assert_array_equal(complete_trajectories(status, 3), [True, False, True])


def test_settings_are_checked():
    with pytest.raises(ValueError, match="trajectories"):
        MorrisSettings(trajectories=1)
    with pytest.raises(ValueError, match="levels"):
        MorrisSettings(levels=1)


def test_figure_is_written(post_screening, tmp_path):
    target = tmp_path / "ranking.png"
    plot_morris_ranking(post_screening.table, target, "Morris screening of pah/post")
    assert target.stat().st_size > 10_000
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

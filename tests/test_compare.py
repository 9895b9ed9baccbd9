"""The head-to-head comparison with real SUMO on the short work zone."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import SHORT
from sumo_platoon.cli import main
from sumo_platoon.experiments.compare import COLUMN_NAMES, compare, run_model
from sumo_platoon.analysis.comparison import zone_from_profile
from sumo_platoon.sumo.prepare.models import ALL_MODELS, SUMO_MODELS
from sumo_platoon.scenario import ScenarioError, load_scenario
from sumo_platoon.io.trajectories import read_trajectories, trajectory_files


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    df = compare(SHORT, out, log=lambda msg: None)
    return out, df


@pytest.mark.slow
def test_every_model_runs_and_has_a_row(comparison):
    out, df = comparison
    assert df["model"].tolist() == ALL_MODELS
    assert set(COLUMN_NAMES) <= set(df.columns)
    assert (df["status"] == "completed").all(), df[["model", "status", "cause"]]
    assert (df["collisions"] == 0).all()
    # the same v_d and the same platoon for everyone: every metric is a number
    for col in ["headway_min_s", "headway_max_s", "speed_error_rms_mps", "decel_max_mps2", "jerk_max_mps3",
                "zone_entry_overspeed_mps"]:
        assert df[col].notna().all(), col
    # no perturbation in the short scenario: no string ratio for anyone, and the table says why
    assert df["string_stability_ratio"].isna().all()
    assert (df["fuel_g_per_km"] > 0).all() and (df["co2_g_per_km"] > df["fuel_g_per_km"]).all()
    assert (df["target_flow_veh_h"] == 3600.0).all()
    on_disk = pd.read_csv(out / "comparison.csv")
    assert on_disk["model"].tolist() == ALL_MODELS
    md = (out / "comparison.md").read_text()
    assert all(f"| {m} |" in md for m in ALL_MODELS)
    assert "String ratio: empty, the scenario has no perturbation" in md
    for m in ALL_MODELS:
        assert trajectory_files(out / m)


@pytest.mark.slow
def test_paper_law_keeps_its_band_and_sumo_models_do_not_start_on_it(comparison):
    _, df = comparison
    paper = df.set_index("model").loc["paper"]
    assert 0.95 < paper["headway_min_s"] and paper["headway_max_s"] < 1.05
    # SUMO's tau is a rear-bumper gap: at tau = T they open the paper's front-to-front spacing
    for m in SUMO_MODELS:
        assert df.set_index("model").loc[m, "headway_max_s"] > 1.1, m


@pytest.mark.slow
def test_sumo_models_drive_and_their_acceleration_is_logged(comparison):
    out, _ = comparison
    traj = read_trajectories(out / "krauss")
    assert set(traj["mode"]) == {"sumo"}
    traj = traj.sort_values(["index", "time"])
    g = traj[traj["index"] == 5]
    dv = np.diff(g["speed"].to_numpy()) / 0.1
    # SUMO's acceleration at t is that of the step ending at t
    np.testing.assert_allclose(g["accel"].to_numpy()[1:], dv, atol=1e-6)
    # Krauss follows the lane limit as a step, not the ramp v_d(x): on the ramp's middle the leader
    # is still well above v_d; a few metres into the zone everybody is at or below its limit
    profile = pd.read_csv(out / "krauss" / "profile.csv")
    start, _, limit = zone_from_profile(profile["x"], profile["v_desired"])
    leader_on_ramp = traj[(traj["index"] == 1) & (traj["v_desired"] < 16.0) & (traj["x"] < start)]
    assert (leader_on_ramp["speed"] - leader_on_ramp["v_desired"]).max() > 1.0
    inside = traj[(traj["edge"] == "zone") & (traj["x"] >= start + 5.0)]
    assert inside["speed"].max() <= limit + 1e-6
    paper = read_trajectories(out / "paper")
    assert set(paper["mode"]) <= {"speed", "spacing"}


def test_a_failing_model_gets_a_row_with_the_reason(tmp_path):
    (row,) = run_model(tmp_path / "missing.toml", "idm", tmp_path / "idm")
    assert row["status"] == "failed"
    assert "scenario file not found" in row["cause"]


def test_controller_model_accepts_sumo_models_and_refuses_others(write_scenario):
    assert load_scenario(write_scenario({"controller": {"model": "eidm"}})).controller.model == "eidm"
    with pytest.raises(ScenarioError) as err:
        load_scenario(write_scenario({"controller": {"model": "kraus"}}))
    assert "[controller].model" in str(err.value) and '"krauss"' in str(err.value)


def test_unknown_model_on_the_command_line_is_a_usage_error(tmp_path, capsys):
    assert main(["compare", str(SHORT), "--out", str(tmp_path), "--models", "paper", "bogus"]) == 2
    err = capsys.readouterr().err
    assert "bogus" in err and "Traceback" not in err


def test_start_on_equilibrium_from_a_scenario_of_the_papers_law(tmp_path, capsys):
    """``--start equilibrium`` on a base scenario of the paper's law: the paper's law starts from the scenario's
    state, a SUMO model on its own steady-state gap (it was refused: the base scenario's law cannot start there)."""
    assert load_scenario(SHORT).controller.model == "paper"
    out = tmp_path / "cmp"
    code = main(["compare", str(SHORT), "--out", str(out), "--models", "paper", "krauss", "--start", "equilibrium",
                 "--end", "10", "--set", "platoon.vehicles=3", "--no-progress"])
    assert code == 0, capsys.readouterr().err
    assert (out / "krauss" / "equilibrium.json").is_file() and not (out / "paper" / "equilibrium.json").exists()
    assert "Initial state: equilibrium" in (out / "comparison.md").read_text()

"""Your own law in place of the paper's: the example ACC, its checks, and the law in run, sweep and compare."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from conftest import SHORT
from sumo_platoon.cli import main
from sumo_platoon.control.law import SPACING, SPEED
from sumo_platoon.control.law import switched_feedback
from sumo_platoon.control.laws import ACC_LAMBDA, linear_acc, spacing_first
from sumo_platoon.control.user_law import LawError, import_law
from sumo_platoon.experiments.compare import compare
from sumo_platoon.scenario import ScenarioError, load_scenario
from sumo_platoon.io.trajectories import read_trajectories, trajectory_files

ACC = "sumo_platoon.control.laws:linear_acc"


def test_linear_acc_by_hand():
    # leader on v_d; follower 2 10 m too far (e2 = 100 - 70 - 20 = +10): cruise (0) is below
    # (0 + 0.1*10)/1 = 1.0; follower 3 5 m too close (e2 = 70 - 55 - 20 = -5): (0 - 0.5)/1 = -0.5 wins
    fb = linear_acc([100.0, 70.0, 55.0], [20.0, 20.0, 20.0], [20.0] * 3, [0.0] * 3, 1.0)
    np.testing.assert_allclose(fb.accel, [0.0, 0.0, -0.5])
    assert fb.mode.tolist() == [SPEED, SPEED, SPACING]
    np.testing.assert_allclose(fb.spacing_error, [np.nan, 10.0, -5.0])
    assert ACC_LAMBDA == 0.1
    # on a ramp (v_d' = -0.02 1/s) the leader brakes with the feedforward y*v_d' = -0.4 m/s^2
    fb = linear_acc([100.0], [20.0], [20.0], [-0.02], 1.0)
    np.testing.assert_allclose(fb.accel, [-0.4])


def test_spacing_first_by_hand():
    # follower 2 in a queue: 5 m/s below v_d (e1 = -5) and 3 m closer than T*y (e2 = 100 - 88 - 1*15 = -3):
    # the paper's switch keeps the speed branch (|e1| > |e2|), spacing_first brakes on the spacing branch
    x, y, v_d = [100.0, 88.0], [15.0, 15.0], [20.0, 20.0]
    paper = switched_feedback(x, y, v_d, [0.0, 0.0], 1.0)
    mine = spacing_first(x, y, v_d, [0.0, 0.0], 1.0)
    assert paper.mode.tolist() == [SPEED, SPEED] and mine.mode.tolist() == [SPEED, SPACING]
    np.testing.assert_allclose(paper.accel, [5.0, 5.0])
    np.testing.assert_allclose(mine.accel, [5.0, -3.0])             # (k2*e2 + y_ahead - y)/T = (-3 + 0)/1
    # e2 >= 0 or nothing ahead: the paper's law exactly
    x, y, v_d = [100.0, 60.0, 35.0], [20.0, 18.0, 22.0], [20.0, 20.0, 20.0]
    np.testing.assert_array_equal(spacing_first(x, y, v_d, [0.0] * 3, 1.0).accel,
                                  switched_feedback(x, y, v_d, [0.0] * 3, 1.0).accel)


def test_a_law_is_checked_where_it_is_named():
    assert import_law(ACC).name == ACC
    with pytest.raises(LawError, match="cannot import 'no_such_module:f': ModuleNotFoundError"):
        import_law("no_such_module:f")
    with pytest.raises(LawError, match="has no function 'nothing'"):
        import_law("sumo_platoon.control.laws:nothing")
    with pytest.raises(LawError, match="does not take the arguments of switched_feedback"):
        import_law("laws_for_tests:two_arguments")


@pytest.mark.parametrize("name, message", [
    ("one_short", r"returned accelerations of shape \(2,\) for 3 vehicle\(s\); expected \(3,\)"),
    ("blows_up", r"returned a non-finite acceleration \(nan\) for member 3 of 3"),
    ("odd_modes", r"returned modes \[7\]; allowed 0 \(speed\) and 1 \(spacing\)"),
])
def test_a_law_that_returns_the_wrong_thing_is_named(name, message):
    law = import_law(f"laws_for_tests:{name}")
    with pytest.raises(LawError, match=f"law laws_for_tests:{name} " + message):
        law(np.array([100.0, 70.0, 40.0]), np.full(3, 20.0), np.full(3, 20.0), np.zeros(3), 1.0,
            np.array([np.nan, 100.0, 70.0]), np.array([np.nan, 20.0, 20.0]), np.ones(3), np.ones(3))


def test_scenario_mistakes_about_the_law_are_one_line_each(write_scenario, tmp_path, capsys):
    for law, expected in [("no_such_module:f", "[controller].law: cannot import 'no_such_module:f'"),
                          ("laws_for_tests:two_arguments", "does not take the arguments of switched_feedback"),
                          ("linear_acc", 'must name a function as "package.module:function"')]:
        path = write_scenario({"controller": {"law": law}}, name=f"{law.replace(':', '_')}.toml")
        assert main(["run", str(path), "--out", str(tmp_path / "never")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expected in err[0], err
    with pytest.raises(ScenarioError) as exc:
        load_scenario(write_scenario({"controller": {"law": ACC, "spacing_policy": "standstill", "model": "idm"}}))
    assert len(exc.value.problems) == 2
    assert "[controller].spacing_policy: is a setting of the paper's law" in str(exc.value)
    assert "it cannot drive with model = 'idm'" in str(exc.value)


def test_a_law_that_fails_during_the_run_stops_it_with_one_line(write_scenario, tmp_path):
    path = write_scenario({"controller": {"law": "laws_for_tests:blows_up"}, "simulation": {"end": 5.0}})
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["status"], summary["reason"]) == ("failed", "plugin_error")
    assert summary["cause"] == ("at t = 0.10 s: law laws_for_tests:blows_up returned a non-finite acceleration "
                                "(nan) for member 10 of 10")


def test_the_example_law_drives_a_run(write_scenario, tmp_path):
    path = write_scenario({"controller": {"law": ACC}})
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    traj = read_trajectories(out)
    assert set(traj["mode"]) == {"speed", "spacing"}
    h = traj["headway"].dropna()
    assert 0.98 < h.min() and h.max() < 1.02          # on the short work zone it keeps T as well
    assert (traj["v_desired"] - traj["speed"]).abs().max() < 0.5
    # the errors logged are the paper's e1 and e2, whatever the law
    np.testing.assert_allclose(traj["e1"], traj["speed"] - traj["v_desired"], atol=1e-9)


def test_the_gains_reach_the_law(write_scenario, tmp_path):
    """speed_gain is passed to the law: a cruise-only law with k1 = 3 closes a 2 m/s speed error 3 times faster."""
    rates = []
    for gain in (1.0, 3.0):
        path = write_scenario({"controller": {"law": "laws_for_tests:cruise", "speed_gain": gain},
                               "platoon": {"vehicles": 1, "perturbations": [{"vehicle": 1, "dv": -2.0}]},
                               "simulation": {"end": 2.0}, "detectors": {"enabled": False}}, name=f"k{gain}.toml")
        out = tmp_path / f"k{gain}"
        assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
        first = read_trajectories(out).iloc[0]
        rates.append(first["accel"] / -first["e1"])
    np.testing.assert_allclose(rates, [1.0, 3.0], rtol=1e-9)


@pytest.mark.slow
def test_the_law_in_a_sweep(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenario = "{SHORT}"\n[set]\nsimulation.end = 20.0\n"controller.law" = "{ACC}"\n'
                     "[grid]\ncontroller.speed_gain = [0.5, 2.0]\n")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "2", "--no-progress"]) == 0
    frame = pd.read_parquet(tmp_path / "out" / "sweep.parquet")
    assert (frame["status"] == "completed").all() and len(frame) == 2
    assert frame["max_speed_error"].nunique() == 2


@pytest.mark.slow
def test_compare_has_a_row_for_the_law_beside_the_paper_and_sumo(tmp_path):
    df = compare(SHORT, tmp_path, ["paper", "krauss", "acc", ACC], log=lambda msg: None)
    assert df["model"].tolist() == ["paper", "krauss", "acc", ACC]
    assert (df["status"] == "completed").all() and (df["collisions"] == 0).all()
    row = df.set_index("model").loc[ACC]
    assert 0.98 < row["headway_min_s"] and row["headway_max_s"] < 1.02
    assert trajectory_files(tmp_path / "linear_acc")
    md = (tmp_path / "comparison.md").read_text()
    assert f"| {ACC} | completed |" in md and "drive the platoon through the same controller" in md
    # the paper's row is the paper's law, not the scenario's
    paper = json.loads((tmp_path / "paper" / "scenario.json").read_text())
    assert paper["controller"]["law"] is None

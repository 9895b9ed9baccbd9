"""The fair start of SUMO's models, and the steady-state check under speed signs and several platoons."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.scenario import PlatoonTable
from sumo_platoon.sumo.prepare.equilibrium import measure_gap
from sumo_platoon.control.profile import SpeedProfile
from sumo_platoon.analysis.validation import VdHistory
from tests.conftest import dump_toml, scenario_dict
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]


def test_vd_history_replays_jumps_and_blends():
    p0 = SpeedProfile(np.array([0.0, 100.0]), np.array([20.0, 20.0]))
    p1 = SpeedProfile(np.array([0.0, 100.0]), np.array([10.0, 10.0]))
    p2 = SpeedProfile(np.array([0.0, 100.0]), np.array([30.0, 30.0]))
    jump = VdHistory(p0, [(10.0, p1)], 0.0)
    assert jump(np.array([50.0]), 9.9)[0] == 20.0 and jump(np.array([50.0]), 10.0)[0] == 10.0
    blend = VdHistory(p0, [(10.0, p1), (15.0, p2)], 10.0)
    assert blend(np.array([50.0]), 12.5)[0] == pytest.approx(17.5)          # a quarter of the way to 10
    # the second blend starts from the first one frozen at t = 15 (15 m/s), reaches 30 at t = 25
    assert blend(np.array([50.0]), 15.0)[0] == pytest.approx(15.0)
    assert blend(np.array([50.0]), 20.0)[0] == pytest.approx(22.5)
    assert blend(np.array([50.0]), 99.0)[0] == pytest.approx(30.0)


@pytest.mark.slow
def test_density_prediction_follows_the_speed_signs(tmp_path):
    out = tmp_path / "vss"
    main(["run", str(ROOT / "scenarios" / "vss_harmonization.toml"), "--out", str(out), "--no-progress"])
    table = pd.read_csv(out / "validation.csv").set_index("detector")
    initial = pd.read_csv(out / "profile.csv")["v_desired"].max()
    e2 = table.loc["e2_road"]
    # the platoon passed under a lower limit than the initial one: the prediction uses that v_d
    assert e2["v_desired"] < initial - 5.0
    assert e2["density_pred"] == pytest.approx(1000.0 / e2["v_desired"], rel=1e-3)
    assert abs(e2["density_err"]) < 0.02 and bool(e2["passed"])
    assert (out / "profile_changes.csv").is_file()
    assert json.loads((out / "summary.json").read_text())["validation"]["passed"]
    assert main(["validate", str(out)]) == 0
    (out / "profile_changes.csv").unlink()      # a folder without the rebuilt profiles is refused, not misjudged
    assert main(["validate", str(out)]) == 2


@pytest.mark.slow
def test_each_platoon_is_checked_with_its_own_ids_and_headway(tmp_path):
    sc = scenario_dict()
    del sc["platoon"]
    sc["simulation"]["end"] = 200.0
    sc["detectors"] = {"list": [{"position": 2000.0}, {"position": 2100.0, "kind": "E2", "length": 30.0, "period": 0.5}]}
    text = dump_toml(sc)
    for pl in ({"id": "a", "vehicles": 6, "time_headway": 1.0, "leader_position": 800.0},
               {"id": "b", "vehicles": 6, "time_headway": 1.5, "leader_position": 500.0}):
        text += "\n[[platoons]]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in pl.items()) + "\n"
    path = tmp_path / "two.toml"
    path.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    table = pd.read_csv(out / "validation.csv")
    assert set(table["platoon"]) == {"a", "b"}
    passages = pd.read_csv(out / "passages.csv")
    assert set(passages["vehicle"].str.split(".").str[0]) == {"a", "b"}   # the loop saw both platoons
    for pid, T in (("a", 1.0), ("b", 1.5)):
        rows = table[table["platoon"] == pid].set_index("kind")
        loop, area = rows.loc["E1"], rows.loc["E2"]
        assert loop["samples"] == 6, pid                        # only this platoon's passages
        assert loop["flow_pred"] == pytest.approx(3600.0 / T) and abs(loop["flow_err"]) < 0.01, pid
        assert area["density_pred"] == pytest.approx(1000.0 / (T * 10.0)) and abs(area["density_err"]) < 0.02, pid
        assert bool(loop["passed"]) and bool(area["passed"]), pid
    summary = json.loads((out / "summary.json").read_text())["validation"]
    assert summary["passed"] and summary["detectors"] == 4
    assert "(" in summary["max_flow_rel_error_at"]             # named with its platoon


@pytest.mark.slow
def test_equilibrium_gap_of_krauss_and_a_start_on_it(write_scenario, tmp_path):
    m = measure_gap("krauss", PlatoonTable(vehicles=2, time_headway=1.0, leader_position=0.0, vehicle_length=5.0),
                    20.0, 0.1)
    assert m["gap_m"] == pytest.approx(2.5 + 20.0, abs=0.05) and abs(m["drift_m"]) < 1e-3
    path = write_scenario({"controller": {"model": "krauss", "initial_state": "equilibrium"},
                           "platoon": {"vehicles": 5}, "simulation": {"end": 20.0}})
    out = tmp_path / "eq"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    rec = json.loads((out / "equilibrium.json").read_text())["platoon"]
    assert rec["settled"] and rec["gap_m"] == pytest.approx(m["gap_m"])
    traj = read_trajectories(out)
    first = traj[traj["time"] == traj["time"].min()]
    assert first["gap"].dropna().to_numpy() == pytest.approx(rec["gap_m"], abs=0.01)
    # on its own steady state nobody brakes before the zone: the slowest speed over 10 s stays at 20 m/s
    early = traj[traj["time"] <= 10.0]
    assert early["speed"].min() > 19.9


@pytest.mark.slow
def test_equilibrium_gap_at_a_speed_netconvert_would_round():
    # the measurement road's limit is v: netconvert's default 2 decimals made it 22.22 m/s (the leader at
    # 22.2222 m/s refused) or 23.46 m/s (both vehicles sped up to it, the gap measured at another speed)
    pl = PlatoonTable(vehicles=2, time_headway=1.0, leader_position=0.0, vehicle_length=5.0)
    for v in (22.2222, 23.456):
        m = measure_gap("krauss", pl, v, 0.1)
        assert m["follower_speed_mps"] == pytest.approx(v, abs=1e-6), v
        assert m["gap_m"] == pytest.approx(2.5 + v, abs=0.05) and abs(m["drift_m"]) < 1e-3, v

"""Several platoons, each with its own T and lane, among SUMO's own traffic."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main
from tests.conftest import dump_toml, scenario_dict

DATA = Path(__file__).parent / "data"


def two_platoons(tmp_path, **extra) -> Path:
    sc = scenario_dict()
    sc["network"]["edges"] = str(DATA / "twolane.edg.xml")
    sc["simulation"]["end"] = 60.0
    del sc["platoon"]
    text = dump_toml(sc) + dump_toml({"traffic": {"routes": [str(DATA / "twolane_flow.rou.xml")]}})
    for pl in ({"id": "a", "vehicles": 5, "time_headway": 1.0, "leader_position": 600.0, "lane": 0,
                "leader": "radar"},
               {"id": "b", "vehicles": 4, "time_headway": 1.5, "leader_position": 500.0, "lane": 1,
                "leader": "radar"}):
        pl.update(extra)
        text += "\n[[platoons]]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in pl.items()) + "\n"
    path = tmp_path / "two.toml"
    path.write_text(text)
    return path


def test_two_platoons_with_background_traffic(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(two_platoons(tmp_path)), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    assert set(summary["platoons"]) == {"a", "b"}
    assert summary["platoons"]["b"]["time_headway"] == 1.5
    traj = pd.read_csv(out / "trajectories.csv")
    traj["platoon"] = traj["vehicle"].str.split(".").str[0]
    assert set(traj["platoon"]) == {"a", "b"}
    for pid, T in (("a", 1.0), ("b", 1.5)):
        h = traj[(traj["platoon"] == pid) & (traj["index"] > 1)]["headway"]
        assert abs(h.median() - T) < 0.02 * T, pid       # each keeps its own headway
    assert summary["background_vehicles"] >= 10            # SUMO's traffic drove too
    vehicles = pd.read_csv(out / "vehicles.csv")
    assert list(vehicles["platoon"].unique()) == ["a", "b"]


def test_overlapping_platoons_are_refused(tmp_path, capsys):
    path = two_platoons(tmp_path)
    path.write_text(path.read_text().replace("lane = 1", "lane = 0").replace("= 500.0", "= 580.0"))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "platoons 'a'" in capsys.readouterr().err


def test_platoon_and_platoons_together_are_refused(tmp_path, capsys):
    path = two_platoons(tmp_path)
    path.write_text("[platoon]\nvehicles = 2\ntime_headway = 1.0\nleader_position = 100.0\n" + path.read_text())
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "not both" in capsys.readouterr().err


@pytest.mark.slow
def test_compare_measures_each_platoon_on_its_own(tmp_path):
    from sumo_platoon.experiments.compare import compare

    df = compare(two_platoons(tmp_path), tmp_path / "cmp", ["paper", "krauss"], log=lambda msg: None)
    assert list(zip(df["model"], df["platoon"])) == [("paper", "a"), ("paper", "b"), ("krauss", "a"), ("krauss", "b")]
    paper = df[df["model"] == "paper"].set_index("platoon")
    assert paper.loc["a", "target_flow_veh_h"] == 3600.0 and paper.loc["b", "target_flow_veh_h"] == 2400.0
    # each platoon's band is its own T: no headway of one platoon counted against the other
    assert 0.9 < paper.loc["a", "headway_min_s"] and paper.loc["a", "headway_max_s"] < 1.2
    assert 1.4 < paper.loc["b", "headway_min_s"]
    assert "| platoon |" in (tmp_path / "cmp" / "comparison.md").read_text()

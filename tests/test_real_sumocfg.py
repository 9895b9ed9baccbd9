"""A 20-car platoon through a work zone imposed on SUMO's own A10KW scenario, loaded from its .sumocfg."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "a10kw_workzone.toml"


@pytest.fixture(scope="module")
def a10(tmp_path_factory):
    out = tmp_path_factory.mktemp("a10kw") / "run"
    code = main(["run", str(SCENARIO), "--out", str(out), "--no-progress"])
    return code, out, json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_the_platoon_crosses_the_zone_in_the_scenarios_own_traffic(a10):
    code, out, summary = a10
    assert code == 0 and summary["status"] == "completed"
    assert summary["vehicles"] == 20 and summary["collisions"] == 0 and not summary["faults"]
    assert summary["background_vehicles"] > 250                  # the config's cars and trucks
    assert 0.98 < summary["headway_min"] and summary["headway_max"] < 1.02
    traj = pd.read_csv(out / "trajectories.csv")
    zone = traj[traj["edge"] == "264308373"]
    assert zone["vehicle"].nunique() == 20                        # everybody went through the zone
    assert (zone["lane"] == 1).all()                              # on the open middle lane
    assert abs(zone["v_desired"] - 16.67).max() < 1e-9


@pytest.mark.slow
def test_the_config_and_the_work_zone_are_what_ran(a10):
    _, out, summary = a10
    cmd = (out / "sumo_command.txt").read_text()
    assert "tools/game/A10KW.sumocfg" in cmd and "--step-length 0.1" in cmd
    assert "osm.passenger_mw.rou.xml" in cmd and "input_additional.add.xml" not in cmd
    # the speed sign showing from the start is in the initial v_d: no change of the limits during the run
    profile = pd.read_csv(out / "profile.csv")
    assert profile["v_desired"].min() == pytest.approx(16.67)
    assert "limit_changes" not in summary
    # the rerouter closed the zone's right lane; the platoon's lanes stayed open
    (closure,) = summary["lane_closures"]
    assert closure["lane"] == "264308373_0" and closure["closed"] and not closure["replanned"]


@pytest.mark.slow
def test_the_detectors_measure_the_steady_state_in_the_zone(a10):
    _, out, summary = a10
    v = pd.read_csv(out / "validation.csv").set_index("detector")
    assert summary["validation"]["passed"]
    assert v.loc["zone", "flow"] == pytest.approx(3600.0, rel=0.01)           # q = 1/T
    assert v.loc["zone_area", "density"] == pytest.approx(1000.0 / 16.67, rel=0.02)   # k = 1/(T v_d)
    assert v.loc["before", "flow"] == pytest.approx(3600.0, rel=0.01)

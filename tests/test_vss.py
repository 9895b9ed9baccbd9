"""Speed limits that change during the run: v_d follows the variable speed sign."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories

DATA = Path(__file__).parent / "data"
VSS = str(DATA / "vss_up.add.xml")


def test_vss_change_mid_run_changes_v_d_and_the_platoon_follows(write_scenario, tmp_path):
    scenario = write_scenario({"traffic": {"additional": [VSS]}, "simulation": {"end": 30.0},
                               "platoon": {"leader_position": 400.0}, "profile": {"ramp_length": 200.0}})
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    changes = pd.read_csv(out / "limit_changes.csv")
    assert changes[["lane", "old", "new"]].values.tolist() == [["up_0", 20.0, 15.0]]
    assert 5.0 <= changes["time"].iloc[0] <= 5.2
    assert changes["lipschitz"].iloc[0] * 1.0 < 1.0          # the ramp rule still holds: M < 1/T

    traj = read_trajectories(out)
    lead = traj[traj["index"] == 1].set_index("time")
    assert np.all(lead.loc[:5.0, "v_desired"] == 20.0)
    assert np.all(lead.loc[5.2:22.0, "v_desired"] == 15.0)      # the leader is on up, far from the ramp
    assert np.all(np.abs(lead.loc[15.0:22.0, "speed"] - 15.0) < 1e-3)   # e1 ~ 5*exp(-10)
    e1 = traj.pivot(index="time", columns="index", values="e1")
    assert np.all(np.abs(e1.loc[25.0]) < np.abs(e1.loc[8.0]))    # every member follows the new limit


def test_setmaxspeed_through_the_plugin_rebuilds_v_d(tmp_path):
    """A user's own libsumo loop changes a lane limit; the attached platoon sees it."""
    import libsumo

    from sumo_platoon.sumo.prepare.network import build_network, sumo_binary
    from sumo_platoon.sumo.plugin import attach_platoon

    net = build_network(DATA / "short.nod.xml", DATA / "short.edg.xml", tmp_path / "short.net.xml")
    routes = tmp_path / "two.rou.xml"
    routes.write_text('<routes><vType id="t" minGap="0"/><route id="r" edges="up zone down"/>'
                      '<vehicle id="a" type="t" route="r" depart="0" departPos="300" departSpeed="20" insertionChecks="none"/>'
                      '<vehicle id="b" type="t" route="r" depart="0" departPos="280" departSpeed="20" insertionChecks="none"/>'
                      '</routes>')
    libsumo.start([sumo_binary("sumo"), "-n", str(net), "-r", str(routes), "--no-step-log", "true", "--step-length", "0.1"])
    try:
        libsumo.simulationStep()
        platoon = attach_platoon(libsumo, ["a", "b"], 1.0, ramp_length=200.0)
        for _ in range(30):
            platoon.step()
            libsumo.simulationStep()
        libsumo.lane.setMaxSpeed("up_0", 16.0)
        for _ in range(150):
            platoon.step()
            libsumo.simulationStep()
        state = platoon.step()
    finally:
        libsumo.close()
    assert [(c.lane, c.old, c.new) for c in platoon.outcome().limit_changes] == [("up_0", 20.0, 16.0)]
    np.testing.assert_allclose(state.v_desired, 16.0)
    assert abs(state.speed[0] - 16.0) < 1e-3


def test_speed_sign_off_the_route_is_a_clear_error(write_scenario, tmp_path, capsys):
    add = tmp_path / "off.add.xml"
    add.write_text('<additional><variableSpeedSign id="far" lanes="zone_0 elsewhere_0">'
                   '<step time="1" speed="5"/></variableSpeedSign></additional>')
    scenario = write_scenario({"traffic": {"additional": [str(add)]}, "route": {"edges": ["up"]}})
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "variableSpeedSign 'far': lane 'zone_0' is off the platoon's route" in err
    assert "lane 'elsewhere_0' is not in the network" in err


def test_limit_change_spread_over_time_keeps_the_leader_on_v_d(write_scenario, tmp_path):
    """With limit_change_time, v_d moves over that time and the feedforward keeps e1 ~ 0."""
    scenario = write_scenario({"traffic": {"additional": [VSS]}, "simulation": {"end": 20.0},
                               "platoon": {"leader_position": 400.0},
                               "profile": {"ramp_length": 200.0, "limit_change_time": 5.0}})
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--no-progress"]) == 0
    lead = read_trajectories(out).query("index == 1").set_index("time")
    np.testing.assert_allclose(lead.loc[7.6, "v_desired"], 17.5, atol=0.11)   # halfway through 5.1..10.1 s
    assert np.all(lead.loc[10.2:, "v_desired"] == 15.0)
    assert np.abs(lead["e1"]).max() < 0.05                 # instead of the 5 m/s jump


def test_blended_profile_keeps_the_ramp_rule():
    from sumo_platoon.control.profile import SpeedProfile
    from sumo_platoon.control.profile import BlendedProfile

    old = SpeedProfile.from_limits([0, 1000], [1000, 2000], [20, 10], 200.0)
    new = SpeedProfile.from_limits([0, 1000], [1000, 2000], [30, 10], 400.0)
    blend = BlendedProfile(old, new, t0=0.0, duration=10.0)
    x = np.linspace(0, 2000, 4001)
    for t in (0.0, 2.5, 5.0, 10.0):
        blend.at(t)
        slope = np.abs(np.diff(blend(x)) / np.diff(x))
        assert slope.max() <= max(old.lipschitz, new.lipschitz) + 1e-12
    blend.at(5.0)
    np.testing.assert_allclose(blend.time_derivative(np.array([0.0, 1500.0])), [1.0, 0.0])

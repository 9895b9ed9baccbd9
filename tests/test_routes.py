"""Routes across several edges and junctions, and the errors for routes that cannot work."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sumolib

from sumo_platoon.cli import main
from sumo_platoon.sumo.route.network import Network, route_geometry
from sumo_platoon.io.trajectories import read_trajectories

DATA = Path(__file__).parent / "data"
JUNCTION = DATA / "junction.toml"


@pytest.fixture(scope="module")
def junction_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("junction")
    assert main(["run", str(JUNCTION), "--out", str(out), "--no-progress"]) == 0
    return out


def test_route_coordinate_is_continuous_across_junctions(junction_run):
    traj = read_trajectories(junction_run)
    assert {":b_1", ":c_0"} <= set(traj["edge"])          # the platoon drove through junction lanes
    net = Network.read(junction_run / "network.net.xml")
    g = route_geometry(net, ["e1", "e2", "e3", "e4"], 1)
    for vid, v in traj.groupby("vehicle"):
        # Euler: x(t + dt) - x(t) = v(t + dt) * dt, on edges and junction lanes alike
        np.testing.assert_allclose(np.diff(v["x"]), v["speed"].to_numpy()[1:] * 0.1, atol=1e-6)
        for k, e in enumerate(g.edges):
            on = v[v["edge"] == e]["x"]
            assert on.empty or (on.min() >= g.start[k] - 1e-6 and on.max() <= g.end[k] + 1e-6), (vid, e)
    # lane changes follow the connections: lane 1 on e1, e2, lane 0 after the lane drop
    lanes = traj.drop_duplicates("edge").set_index("edge")["lane"]
    assert lanes["e1"] == 1 and lanes["e2"] == 1 and lanes["e3"] == 0


def test_profile_matches_the_platoons_lanes(junction_run):
    """v_d never exceeds the limit of the lane the platoon is on and reaches it away from ramps."""
    net = sumolib.net.readNet(str(junction_run / "network.net.xml"))
    profile = pd.read_csv(junction_run / "profile.csv")
    g = route_geometry(Network.read(junction_run / "network.net.xml"), ["e1", "e2", "e3", "e4"], 1)
    ramp = 150.0
    for k, lane_id in enumerate(g.lane_ids):
        limit = net.getLane(lane_id).getSpeed()
        x = np.linspace(g.start[k], g.end[k], 200)
        v_d = np.interp(x, profile["x"], profile["v_desired"])
        assert np.all(v_d <= limit + 1e-9), lane_id
        inner = (x > g.start[k] + ramp) & (x < g.end[k] - ramp)
        np.testing.assert_allclose(v_d[inner], limit)
    assert net.getLane("e2_0").getSpeed() == 20.0 and g.speed_limit[1] == 30.0   # its own lane counts


@pytest.mark.parametrize("changes, words", [
    ({"route": {"edges": ["e1", "e3", "e4"]}}, ["not connected", "'e1'", "'e3'"]),
    ({"platoon": {"lane": 2}}, ["edge 'e1'", "lane 2 does not exist"]),
    ({"platoon": {"lane": 0}}, ["lane 0 of edge 'e2'", "no connection", "'e3'"]),
    ({"route": {"edges": ["e1", "e2", "nowhere"]}}, ["'nowhere'", "not in the network"]),
])
def test_unusable_routes_are_clear_errors(write_scenario, capsys, changes, words):
    scenario = write_scenario(changes, base=JUNCTION)
    assert main(["run", str(scenario), "--out", str(scenario.parent / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    for w in words:
        assert w in err

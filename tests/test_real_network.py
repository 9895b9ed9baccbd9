"""A real network from the eclipse-sumo wheel: route coordinate, profile and a short run."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import sumo
import sumolib

from sumo_platoon.cli import main
from sumo_platoon.sumo.route.network import Network, route_geometry
from sumo_platoon.scenario import load_scenario
from sumo_platoon.io.trajectories import read_trajectories

REAL = Path(__file__).resolve().parents[1] / "scenarios" / "real_links.toml"


def test_real_links_route_profile_and_run(tmp_path):
    sc = load_scenario(REAL)
    net_path = Path(sc.network.net)
    assert net_path.is_relative_to(Path(sumo.SUMO_HOME).resolve())      # found in the wheel, not copied
    edges = list(sc.route.edges)
    g = route_geometry(Network.read(net_path), edges, sc.platoon.lane)
    assert g.lane_index == [0, 1, 1, 1, 1, 0] and np.all(g.start[1:] > g.end[:-1])   # junction lanes between
    out = tmp_path / "run"
    assert main(["run", str(REAL), "--out", str(out), "--no-progress", "--end", "25"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    traj = read_trajectories(out)
    assert traj["edge"].str.startswith(":").any()                         # drove through junctions
    for vid, v in traj.groupby("vehicle"):
        # Euler: x(t + dt) - x(t) = v(t + dt) * dt, on edges and junction lanes alike
        np.testing.assert_allclose(np.diff(v["x"]), v["speed"].to_numpy()[1:] * 0.1, atol=1e-6)
        for k, e in enumerate(edges):
            on = v[v["edge"] == e]
            assert on.empty or (on["x"].min() >= g.start[k] - 1e-6 and on["x"].max() <= g.end[k] + 1e-6), (vid, e)
            assert on.empty or set(on["lane"]) == {g.lane_index[k]}, (vid, e)
    # v_d: never above the limit of the lane the platoon is on, and it ramps from 22.22 to 33.33 m/s
    net = sumolib.net.readNet(str(net_path))
    profile = pd.read_csv(out / "profile.csv")
    ramp = sc.profile.ramp_length
    for k, lane_id in enumerate(g.lane_ids):
        limit = net.getLane(lane_id).getSpeed()
        x = np.linspace(g.start[k], g.end[k], 100)
        assert np.all(np.interp(x, profile["x"], profile["v_desired"]) <= limit + 1e-9), lane_id
    assert g.speed_limit[0] < g.speed_limit[1]
    np.testing.assert_allclose(profile["v_desired"].iloc[[0, -1]], [g.speed_limit[0], g.speed_limit[-1]])
    np.testing.assert_allclose(summary["profile_lipschitz"], (g.speed_limit[1] - g.speed_limit[0]) / ramp)
    on_ramp = traj[(traj["x"] > g.end[0] + 10) & (traj["x"] < g.end[0] + ramp - 10)]
    assert on_ramp["v_desired"].diff().dropna().abs().max() > 0 and len(on_ramp) > 0   # v_d varies there
    followers = traj[traj["index"] > 1]
    assert np.all(np.abs(followers["headway"] - 1.0) < 0.05)
    assert traj["e1"].abs().max() < 1.0


RAMP = Path(__file__).resolve().parents[1] / "scenarios" / "real_ramp.toml"


def test_real_ramp_merges_into_main_line_traffic(tmp_path):
    """The on-ramp of the wheel's highway network: ramp meter switched green by the scenario,
    the acceleration lane ends, the platoon joins the main line's right lane among its traffic."""
    sc = load_scenario(RAMP)
    g = route_geometry(Network.read(Path(sc.network.net)), list(sc.route.edges), 0, True)
    assert g.moves == [(4, 0, 1)]                                          # E0: lane 0 -> 1
    assert "189597495_0" in {lane for lane, _ in g.move_lanes[0]}         # the main line behind is searched
    out = tmp_path / "run"
    assert main(["run", str(RAMP), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0 and summary["background_vehicles"] > 20
    (move,) = summary["lane_moves"]
    assert move["time"] is not None and not move["forced"] and move["leader_x"] < move["end_x"]
    traj = read_trajectories(out)
    assert (traj["edge"] == "191842213").any() and set(traj[traj["edge"] == "191842213"]["lane"]) == {0}
    assert traj[traj["edge"].isin(["201283198", "201283198.145"])]["speed"].min() > 15.0   # no stop at J2
    profile = pd.read_csv(out / "profile.csv")
    assert profile["v_desired"].min() == g.speed_limit[0] and profile["v_desired"].max() == g.speed_limit[-1]
    headway = traj[traj["index"] > 1]["headway"].dropna()   # NaN: leaders after the first ones arrived
    assert len(headway) > 2000 and np.all(np.abs(headway - 1.0) < 0.05)
    assert traj["e1"].abs().max() < 1.0 and traj["accel"].abs().max() < 3.0

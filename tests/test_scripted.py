"""Scripted vehicles: a leader's speed profile in time ([script]) and vehicles of their own ([[scripted]])."""
from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.control.script import LaneChanges, Motions, base_knots, bumper_gap
from sumo_platoon.scenario import ScenarioError, load_scenario, validate
from sumo_platoon.scenario.battery import road_files
from sumo_platoon.scenario.writer import scenario_toml
from sumo_platoon.sumo.run import run_scenario


def test_a_braking_profile_stops_and_holds():
    # 20 m/s from t = 1; -4 m/s^2 from t = 2: 0 at t = 2 + 20/4 = 7; +1 m/s^2 from t = 10: 5 m/s at t = 15
    t, v = base_knots(1.0, 20.0, [2.0, 10.0], [-4.0, 1.0])
    m = Motions(1.0, [20.0], [([2.0, 10.0], [-4.0, 1.0])], [(0.0, 0.2, 0.0, None)])
    for time, speed in ((1.5, 20.0), (3.0, 16.0), (7.0, 0.0), (9.0, 0.0), (15.0, 5.0)):
        assert m.speed(time)[0] == pytest.approx(speed)
    assert 7.0 in t.tolist() and v[list(t).index(7.0)] == 0.0   # the stop is a knot: the speed is exact there


def test_a_sinusoid_rides_on_the_base_speed_for_its_cycles():
    # 2 m/s at 0.5 Hz from t = 4 for 2 cycles (until t = 8) on 10 m/s: 12 at t = 4.5, 8 at t = 5.5, 10 after 8
    m = Motions(0.0, [10.0, 1.0], [([], []), ([], [])], [(2.0, 0.5, 4.0, 2.0), (3.0, 0.5, 0.0, None)])
    np.testing.assert_allclose(m.speed(4.5)[0], 12.0)
    np.testing.assert_allclose(m.speed(5.5)[0], 8.0)
    np.testing.assert_allclose(m.speed(8.5)[0], 10.0)
    assert m.speed(1.5)[1] == 0.0   # 1 - 3 m/s: never below 0


def test_a_lane_change_starts_once_at_its_gap_and_time():
    lc = LaneChanges([0, -1, 1], [2.0, 0.0, 0.0], [10.0, math.nan, math.nan])
    assert lc.due(1.0, [5.0, 0.0, math.nan]).tolist() == [False, False, True]    # too early; none; time rule only
    assert lc.due(2.0, [12.0, 0.0, math.nan]).tolist() == [False, False, False]  # gap too large; 3rd already
    assert lc.due(2.1, [10.0, 0.0, math.nan]).tolist() == [True, False, False]
    assert lc.due(2.2, [1.0, 0.0, math.nan]).tolist() == [False, False, False]
    # the one ahead's rear minus the one behind's front, whichever is ahead
    np.testing.assert_allclose(bumper_gap([100.0, 50.0], 5.0, [80.0, 70.0], 4.0), [15.0, 16.0])


def _base(tmp_path, **tables):
    for name, text in road_files(16.67).items():
        (tmp_path / name).write_text(text)
    raw = {"simulation": {"end": 12.0}, "network": {"nodes": str(tmp_path / "road.nod.xml"),
                                                     "edges": str(tmp_path / "road_16_67.edg.xml")},
           "route": {"edges": ["road"]},
           "platoon": {"vehicles": 2, "time_headway": 1.0, "speed": 16.67, "leader_position": 200.0},
           "detectors": {"enabled": False}}
    return raw | tables


@pytest.mark.parametrize("tables, problem", [
    ({"script": {"segments": [{"at": 3.0, "accel": -1.0}, {"at": 2.0, "accel": 0.0}]}},
     "[script].segments: must be in increasing 'at'"),
    ({"script": {"sine_frequency": 0.5}}, "[script].sine_frequency: acts only with a sine_amplitude > 0"),
    ({"script": {"platoon": "other"}}, "[script].platoon: names no platoon"),
    ({"scripted": [{"position": 300.0, "speed": 10.0, "change_gap": 5.0, "gap_to": "platoon.1"}]},
     "[[scripted]][0].change_gap: acts only with change_lane"),
    ({"scripted": [{"position": 300.0, "speed": 10.0, "change_lane": 0, "change_gap": 5.0}]},
     "[[scripted]][0]: gap_to and change_gap go together"),
    ({"scripted": [{"position": 300.0, "speed": 10.0, "change_lane": 0, "change_gap": 5.0, "gap_to": "x.9"}]},
     "[[scripted]][0].gap_to: must name a platoon member"),
    ({"scripted": [{"id": "a", "position": 300.0, "speed": 1.0}, {"id": "a", "position": 400.0, "speed": 1.0}]},
     "[[scripted]][1].id: 'a' is another vehicle's id"),
    ({"scripted": [{"position": 300.0}]}, "[[scripted]][0].speed: missing"),
])
def test_a_scripted_key_that_cannot_act_is_refused(tmp_path, tables, problem):
    with pytest.raises(ScenarioError) as err:
        validate(_base(tmp_path, **tables), "s.toml")
    assert any(problem in line for line in err.value.problems), err.value.problems


def test_a_written_scenario_reads_back_float_for_float(tmp_path):
    raw = _base(tmp_path, script={"segments": [{"at": 0.1 + 0.2, "accel": -1 / 3}]},
                scripted=[{"id": "c", "position": 300.0 / 7, "speed": 11.11, "lane": 1}])
    raw["platoon"]["perturbations"] = [{"vehicle": 2, "dx": 2 ** 0.5}]
    assert tomllib.loads(scenario_toml(raw, "a header\nof two lines")) == raw


def test_a_scripted_leader_and_a_cutter_drive_their_profiles_in_sumo(tmp_path):
    # the platoon's leader brakes at 3 m/s^2 from t = 6 s; a cutter 5.56 m/s slower on lane 1 starts its
    # change at a 10 m gap ahead of the leader at 2 m/s lateral
    raw = _base(tmp_path, script={"segments": [{"at": 6.0, "accel": -3.0}]},
                scripted=[{"id": "cutter", "position": 240.0, "lane": 1, "speed": 11.11, "change_lane": 0,
                           "gap_to": "platoon.1", "change_gap": 10.0, "lateral_speed": 2.0}])
    raw["platoon"]["leader"] = "radar"
    path = tmp_path / "s.toml"
    path.write_text(scenario_toml(raw))
    out = tmp_path / "run"
    run_scenario(load_scenario(path), out, progress=False, hooks=[])
    summary = json.loads((out / "summary.json").read_text())
    traj = pd.read_parquet(out / "trajectories.parquet")
    lead = traj[traj["index"] == 1]
    expected = Motions(0.1, [16.67], [([6.0], [-3.0])], [(0.0, 0.2, 0.0, None)])
    np.testing.assert_allclose(lead["speed"], [expected.speed(t)[0] for t in lead["time"]], atol=1e-9)
    cutter = pd.read_csv(out / "scripted.csv")
    start = summary["scripted"]["cutter"]["lane_change_start_s"]
    # it waited for its gap: (240 - 5 - 200) m closing at 5.56 m/s reaches 10 m after about 4.5 s
    gap_at = 240.0 - 5.0 - 200.0 - 5.56 * (start - 0.1)
    assert 9.4 < gap_at <= 10.0 + 1e-9
    moving = cutter[(cutter["time"] > start) & (cutter["lane"] == 1) & (cutter["lateral"] > -1.5)]
    assert np.diff(moving["lateral"]).round(9).tolist() == [-0.2] * (len(moving) - 1)   # 2 m/s, 0.1 s steps
    entry = summary["scripted"]["cutter"]["lane_entry"]
    assert entry["time"] > start and entry["ttc_s"] > 0
    np.testing.assert_allclose(cutter["speed"], 11.11)

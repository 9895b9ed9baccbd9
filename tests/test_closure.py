"""A closed lane: the platoon moves to an open lane before the taper, as a whole."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories

CLOSURE = Path(__file__).resolve().parents[1] / "scenarios" / "motorway_closure.toml"


def test_platoon_leaves_the_closed_lane_as_a_whole(tmp_path):
    out = tmp_path / "run"
    args = ["run", str(CLOSURE), "--out", str(out), "--no-progress", "--set", "traffic.routes=[]",
            "--set", "platoon.vehicles=4", "--end", "75"]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    (move,) = summary["lane_moves"]
    assert (move["edge"], move["from_lane"], move["to_lane"], move["forced"]) == ("approach", 0, 1, False)
    traj = read_trajectories(out)
    assert set(traj[traj["edge"] == "zone"]["lane"]) == {1}              # nobody on the closed lane
    # every member changed lane at the same step
    first_on_1 = traj[traj["lane"] == 1].groupby("vehicle")["time"].min()
    assert first_on_1.nunique() == 1 and first_on_1.iloc[0] >= move["time"]
    assert traj[traj["time"] == first_on_1.iloc[0]]["x"].max() < 2000.0   # before the closure
    followers = traj[traj["index"] > 1]
    assert np.all(np.abs(followers["headway"] - 1.2) < 0.03)          # the move left the spacing alone


def test_closed_lane_without_change_lanes_is_a_clear_error(tmp_path, capsys):
    args = ["run", str(CLOSURE), "--out", str(tmp_path / "o"), "--no-progress", "--set", "platoon.change_lanes=false"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "lane 0 of edge 'approach' has no connection to edge 'zone'" in err
    assert "change_lanes = true" in err


COLUMN = Path(__file__).parent / "data" / "closure_column.rou.xml"


def test_platoon_waits_for_a_gap_in_a_busy_target_lane(tmp_path):
    """A column of cars alongside and behind the platoon on the target lane: the platoon
    slows down at most at move_decel, lets the column pass, moves before the closure, no collision."""
    out = tmp_path / "run"
    args = ["run", str(CLOSURE), "--out", str(out), "--no-progress", "--set", f"traffic.routes=['{COLUMN}']",
            "--set", "platoon.vehicles=4", "--end", "60"]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    (move,) = summary["lane_moves"]
    assert move["time"] is not None and not move["forced"]
    assert move["waited_steps"] > 0 and move["slowed_steps"] > 0      # the column made it slow down
    assert move["leader_x"] < move["end_x"]
    traj = read_trajectories(out)
    assert set(traj[traj["edge"] == "zone"]["lane"]) == {1}
    first_on_1 = traj[traj["lane"] == 1].groupby("vehicle")["time"].min()
    assert first_on_1.nunique() == 1
    assert traj[traj["time"] == first_on_1.iloc[0]]["x"].max() < 2000.0   # moved before the closure
    before = traj[traj["time"] < move["time"]]
    assert before["accel"].min() >= -move["move_decel"] - 1e-6             # waited with ordinary braking
    assert traj[traj["index"] > 1]["gap"].min() > 0.0


def test_platoon_that_cannot_stop_before_the_closed_lane_is_refused(tmp_path, capsys):
    args = ["run", str(CLOSURE), "--out", str(tmp_path / "o"), "--no-progress",
            "--set", "platoon.leader_position=1950.0", "--set", "platoon.vehicles=2"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "leader_position" in err and "move_decel" in err and "needs" in err

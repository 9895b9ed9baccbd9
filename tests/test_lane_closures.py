"""SUMO's own closures during a run (rerouter, setDisallowed), and SUMO's models on the paper's road."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run.hooks import RunHook, default_hooks
from sumo_platoon.sumo.run import run_scenario
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]
REROUTER = ROOT / "scenarios" / "rerouter_closure.toml"
VSS = ROOT / "scenarios" / "vss_harmonization.toml"


def run(scenario, out, *extra):
    code = main(["run", str(scenario), "--out", str(out), "--no-progress", *extra])
    return code, json.loads((Path(out) / "summary.json").read_text()), read_trajectories(Path(out))


def assert_moved_off_in_time(summary, traj, closed_at):
    (closure,) = summary["lane_closures"]
    assert (closure["lane"], closure["closed"], closure["replanned"], closure["move_edges"], closure["in_time"]) \
        == ("s2_0", True, True, ["s1"], True)
    assert closed_at <= closure["time"] < closed_at + 0.25          # seen at the next step
    (move,) = summary["lane_moves"]
    assert (move["edge"], move["from_lane"], move["to_lane"], move["forced"]) == ("s1", 0, 1, False)
    assert move["time"] >= closure["time"] and move["leader_x"] < move["end_x"] == 2000.0
    assert traj[traj["edge"] == "s2"]["lane"].min() >= 1             # nobody on the closed lane
    assert summary["collisions"] == 0


@pytest.mark.slow
def test_a_rerouter_closure_moves_the_platoon_off_the_lane_in_time(tmp_path):
    code, summary, traj = run(REROUTER, tmp_path / "run")
    assert code == 0
    assert_moved_off_in_time(summary, traj, 20.0)
    # without the closure the platoon stays on its lane: the rerouter is what moved it
    code, summary, traj = run(REROUTER, tmp_path / "none", "--set", "traffic.additional=[]")
    assert "lane_closures" not in summary and "lane_moves" not in summary
    assert set(traj["lane"]) == {0}


@pytest.mark.slow
def test_a_busy_target_lane_makes_the_platoon_wait_but_it_moves_before_the_end(tmp_path):
    """Seed 5: the target lane is full of the cars the closure pushed there; the platoon slows, waits, moves."""
    code, summary, traj = run(REROUTER, tmp_path / "run", "--set", "simulation.seed=5")
    assert_moved_off_in_time(summary, traj, 20.0)
    (move,) = summary["lane_moves"]
    assert move["waited_steps"] > 100 and move["slowed_steps"] > 0


class Disallow(RunHook):
    """Closes a lane with lane.setDisallowed at a given time, as a user's TraCI code would."""

    def __init__(self, lane: str, at: float):
        self.lane, self.at, self.done = lane, at, False

    def after_step(self, p, kernel, state) -> None:
        if not self.done and kernel.time() >= self.at:
            kernel.sumo.lane.setDisallowed(self.lane, ["passenger"])
            self.done = True


def test_set_disallowed_during_the_run_moves_the_platoon(tmp_path):
    sc = load_scenario(REROUTER, {"traffic.additional": [], "traffic.routes": [], "simulation.end": 60.0})
    summary = run_scenario(sc, tmp_path / "run", progress=False, hooks=[*default_hooks(), Disallow("s2_0", 15.0)])
    traj = read_trajectories(tmp_path / "run")
    assert summary["status"] == "completed"
    assert_moved_off_in_time(summary, traj, 15.0)
    (move,) = summary["lane_moves"]
    assert move["waited_steps"] == 0          # an empty road: the move starts at the trigger


@pytest.mark.slow
def test_a_closure_off_the_platoons_lanes_changes_nothing(tmp_path):
    sc = load_scenario(REROUTER, {"traffic.additional": [], "traffic.routes": [], "simulation.end": 30.0})
    summary = run_scenario(sc, tmp_path / "run", progress=False, hooks=[Disallow("s2_2", 5.0)])
    # only the platoon's lanes (and those its moves lead to) are watched: s2_2 is neither
    assert "lane_closures" not in summary and "lane_moves" not in summary
    assert set(read_trajectories(tmp_path / "run")["lane"]) == {0}


@pytest.mark.slow
def test_a_sumo_model_gets_the_lane_move_and_follows_the_closure(tmp_path):
    code, summary, traj = run(REROUTER, tmp_path / "run", "--set", "controller.model=krauss")
    assert set(traj["mode"]) == {"sumo"}
    assert_moved_off_in_time(summary, traj, 20.0)


@pytest.mark.slow
def test_a_sumo_models_v_d_follows_the_speed_signs(tmp_path):
    code, summary, traj = run(VSS, tmp_path / "run", "--set", "controller.model=idm", "--end", "80")
    assert [c["time"] for c in summary["limit_changes"]][:3] == pytest.approx([20.1, 40.1, 50.1])
    assert (tmp_path / "run" / "profile_changes.csv").is_file()
    # the logged v_d is the rebuilt one: after the signs show 80 km/h it is below 120 km/h on s2
    late = traj[(traj["time"] > 70.0) & (traj["edge"] == "s2")]
    assert late["v_desired"].max() < 33.0


@pytest.mark.slow
def test_a_sumo_model_with_the_radar_is_measured_by_it_and_drives_as_before(tmp_path):
    """The radar changes what is measured (gaps to whatever is ahead), never what SUMO's model does."""
    common = ["--set", "controller.model=krauss", "--end", "40", "--set", "platoon.change_lanes=false",
              "--set", "traffic.additional=[]"]
    _, _, order = run(REROUTER, tmp_path / "order", *common, "--set", "platoon.leader=platoon")
    _, _, radar = run(REROUTER, tmp_path / "radar", *common, "--set", "platoon.leader=radar")
    pd.testing.assert_series_equal(order["x"], radar["x"])
    pd.testing.assert_series_equal(order["speed"], radar["speed"])
    # the radar's gap is to the nearest vehicle ahead on the lane: never more than to the member ahead
    both = order["gap"].notna() & radar["gap"].notna()
    assert (radar["gap"][both] <= order["gap"][both] + 1e-6).all()

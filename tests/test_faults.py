"""Faults during a real SUMO run: collisions, vanished vehicles, plugin exceptions; reproducibility."""
import hashlib
import json
from pathlib import Path

import pytest

from sumo_platoon.cli import main
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run.hooks import RunHook
from sumo_platoon.sumo.run import run_scenario
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).parents[1]
TIMING = ("wall_seconds", "loop_seconds", "step_seconds", "loop_cpu_seconds")


def summary_of(out):
    return json.loads((Path(out) / "summary.json").read_text())


IMPOSSIBLE = {"platoon": {"vehicles": 3, "speed": 10.0, "time_headway": 0.6,
                          "perturbations": [{"vehicle": 2, "dx": 0.0, "dv": 8.0}]},
              "simulation": {"end": 20.0}}


def test_collision_continue_is_counted_and_the_exit_says_failed(write_scenario, tmp_path, capsys):
    sc = write_scenario(IMPOSSIBLE | {"simulation": {"end": 20.0, "on_collision": "continue"}})
    code = main(["run", str(sc), "--out", str(tmp_path / "out"), "--no-progress"])
    s = summary_of(tmp_path / "out")
    assert code == 1
    assert s["status"] == "completed" and s["collisions"] >= 1
    assert s["time_end"] == pytest.approx(20.0 - 0.1, abs=0.11)  # went on to the end
    ev = s["collision_events"][0]
    assert ev["collider"] == "platoon.2" and ev["victim"] == "platoon.1" and 0 < ev["time"] < 5


def test_collision_stop_ends_the_run_with_ids_and_time(write_scenario, tmp_path, capsys):
    sc = write_scenario(IMPOSSIBLE | {"simulation": {"end": 20.0, "on_collision": "stop"}})
    code = main(["run", str(sc), "--out", str(tmp_path / "out"), "--no-progress"])
    s = summary_of(tmp_path / "out")
    assert code == 1 and s["status"] == "failed" and s["reason"] == "collision" and s["phase"] == "loop"
    assert "platoon.2 hit platoon.1" in s["cause"] and "t = " in s["cause"]
    assert s["time_end"] < 5
    traj = read_trajectories(tmp_path / "out")
    assert traj["time"].max() <= s["collision_events"][0]["time"]


class RemoveVehicle(RunHook):
    """Removes a platoon vehicle from SUMO behind the controller's back."""

    def __init__(self, vehicle="platoon.5", at=5.0):
        self.vehicle, self.at, self.done = vehicle, at, False

    def after_step(self, p, kernel, state):
        if not self.done and kernel.time() >= self.at:
            kernel.remove_vehicles([self.vehicle])
            self.done = True


@pytest.mark.parametrize("on_lost", ["continue", "stop"])
def test_vehicle_removed_from_outside(write_scenario, tmp_path, on_lost):
    sc = load_scenario(write_scenario({"simulation": {"on_vehicle_lost": on_lost}}))
    s = run_scenario(sc, tmp_path / "run", progress=False, hooks=[RemoveVehicle()])
    assert s["faults"] and s["faults"][0]["vehicle"] == "platoon.5"
    assert s["faults"][0]["time"] == pytest.approx(5.0, abs=0.11)
    traj = read_trajectories(tmp_path / "run")
    assert traj[traj["index"] == 5]["time"].max() < 5.1
    if on_lost == "stop":
        assert s["status"] == "failed" and s["reason"] == "vehicle_lost" and "platoon.5" in s["cause"]
        assert traj["time"].max() < 5.1
    else:
        assert s["status"] == "completed" and s["collisions"] == 0
        # vehicle 6 now follows vehicle 4: twice the gap at first, then back to T
        v6 = traj[traj["index"] == 6].sort_values("time")
        after = v6[v6["time"] > 5.0]
        assert after["headway"].iloc[0] > 1.8
        assert after["headway"].iloc[-1] == pytest.approx(1.0, abs=0.01)


class Broken(RunHook):
    def after_step(self, p, kernel, state):
        if kernel.time() > 3.0:
            raise ValueError("user plugin bug")


def test_exception_in_plugin_code_stops_cleanly(write_scenario, tmp_path):
    sc = load_scenario(write_scenario())
    out = tmp_path / "run"
    s = run_scenario(sc, out, progress=False, hooks=[Broken()])
    assert s["status"] == "failed" and s["reason"] == "plugin_error"
    assert "user plugin bug" in s["cause"] and "Broken" in s["cause"]
    assert "ValueError: user plugin bug" in (out / "plugin_error.txt").read_text()
    traj = read_trajectories(out)
    assert 2.9 < traj["time"].max() < 3.2
    assert summary_of(out)["status"] == "failed"
    assert not list(out.glob("*.part"))


def _digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.mark.slow
def test_perturbed_paper_scenario_is_reproducible_bit_for_bit(tmp_path):
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["run", str(ROOT / "scenarios/workzone_perturbed.toml"), "--out", str(out), "--no-progress",
                     "--set", "output.parquet=false", "--set", "detectors.enabled=false"]) == 0
    assert _digest(outs[0] / "trajectories.csv") == _digest(outs[1] / "trajectories.csv")
    a, b = (summary_of(o) for o in outs)
    for s in (a, b):
        for k in TIMING:
            s.pop(k, None)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    # provenance: versions, the resolved scenario, the exact SUMO command
    assert "1.28" in a["sumo_version"] and a["package_version"]
    resolved = json.loads((outs[0] / "scenario.json").read_text())
    assert resolved["platoon"]["perturbations"][0]["dx"] == 10.0 and resolved["simulation"]["seed"] == 42
    cmd = (outs[0] / "sumo_command.txt").read_text()
    assert "--seed 42" in cmd and str(outs[0]) in cmd

"""Real SUMO runs through libsumo: the short work zone and the paper's two scenarios."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.analysis.metrics import decay_envelope_ratio
from sumo_platoon.control import delta as max_error

from conftest import SHORT
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).parents[1]


def run(scenario, out, *extra):
    code = main(["run", str(scenario), "--out", str(out), "--no-progress", *extra])
    summary = json.loads((Path(out) / "summary.json").read_text())
    return code, summary, read_trajectories(Path(out))


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    return run(SHORT, tmp_path_factory.mktemp("short"))


def test_short_run_band_and_no_collision(short_run):
    code, summary, traj = short_run
    assert code == 0 and summary["status"] == "completed"
    assert summary["collisions"] == 0
    assert summary["vehicles"] == 10 and traj["vehicle"].nunique() == 10
    h = traj["headway"].dropna()
    assert h.min() >= 0.98 and h.max() <= 1.04          # the paper's band
    assert summary["headway_min"] == pytest.approx(h.min())
    # every vehicle went through the whole ramp into the zone
    last = traj[traj["index"] == 10]
    assert last["x"].iloc[-1] > 1500.0 + 200.0
    assert last["v_desired"].iloc[-1] == pytest.approx(10.0)
    assert abs(last["speed"].iloc[-1] - 10.0) < 0.05


def test_commanded_acceleration_is_applied(short_run):
    """The speed SUMO reports at t + dt equals speed(t) + accel(t)*dt."""
    _, summary, traj = short_run
    dt = summary["step_length"]
    for _, v in traj.groupby("vehicle"):
        v = v.sort_values("time")
        expected = (v["speed"] + v["accel"] * dt).to_numpy()[:-1]
        reported = v["speed"].to_numpy()[1:]
        np.testing.assert_allclose(reported, np.maximum(expected, 0), atol=1e-9)
    assert (traj["mode"] == "spacing").any() and (traj["mode"] == "speed").any()


def test_positions_follow_sumo_integration(short_run):
    """Euler update: x(t + dt) = x(t) + v(t + dt)*dt along the route coordinate, across edges."""
    _, summary, traj = short_run
    dt = summary["step_length"]
    v = traj[traj["index"] == 1].sort_values("time")
    np.testing.assert_allclose(np.diff(v["x"]), v["speed"].to_numpy()[1:] * dt, atol=1e-6)
    assert set(v["edge"]) >= {"up", "zone"}


def test_same_seed_same_trajectories(short_run, tmp_path):
    run(SHORT, tmp_path)
    _, _, traj = short_run
    again = read_trajectories(tmp_path)
    pd.testing.assert_frame_equal(traj, again)


def test_arrived_vehicles_leave_the_platoon(write_scenario, tmp_path):
    # a 3 km route: the leader reaches its end, the next one becomes leader
    sc = write_scenario({"simulation": {"end": 200.0}, "platoon": {"vehicles": 3, "leader_position": 2900.0}})
    code, summary, traj = run(sc, tmp_path / "out")
    assert code == 0
    last_time = traj.groupby("index")["time"].max()
    assert last_time[1] < last_time[3]
    # once 1 has left, 2 leads: no vehicle ahead, speed branch
    after = traj[(traj["time"] > last_time[1]) & (traj["index"] == 2)]
    assert len(after) > 0 and after["headway"].isna().all() and (after["mode"] == "speed").all()
    assert summary["collisions"] == 0


def test_collision_is_detected_and_counted(write_scenario, tmp_path):
    # vehicle 2 starts right behind vehicle 1 (6 m front to front, 5 m long) 8 m/s faster
    sc = write_scenario({"platoon": {"vehicles": 2, "speed": 10.0, "time_headway": 0.6,
                                     "perturbations": [{"vehicle": 2, "dx": 0.0, "dv": 8.0}]},
                         "simulation": {"end": 20.0, "on_collision": "stop"}})
    code, summary, _ = run(sc, tmp_path / "out")
    assert code == 1
    assert summary["status"] == "failed" and summary["reason"] == "collision" and summary["collisions"] >= 1
    ev = summary["collision_events"][0]
    assert ev["collider"] == "platoon.2" and ev["victim"] == "platoon.1"
    assert (tmp_path / "out" / "collisions.xml").read_text().count("<collision ") >= 1


@pytest.mark.slow
def test_paper_scenario_1(tmp_path):
    """Scenario 1 at 0.1 s: headway within 1.5% of T for every follower; vehicle 100 tracks v_d."""
    code, s, traj = run(ROOT / "scenarios/workzone.toml", tmp_path, "--set", "output.parquet=false")
    assert code == 0 and s["collisions"] == 0
    assert 0.985 <= s["headway_min"] and s["headway_max"] <= 1.015
    assert s["last_vehicle"]["index"] == 100 and s["last_vehicle"]["max_speed_error"] < 0.3
    # the whole platoon did get into the zone and settled there
    v100 = traj[traj["index"] == 100]
    assert (v100["v_desired"] == 10.0).sum() * s["step_length"] > 60.0


@pytest.mark.slow
def test_paper_scenario_2(tmp_path):
    """Scenario 2: vehicle 3 displaced 10 m; the perturbation decays; vehicle 100 is unaffected."""
    code, s, traj = run(ROOT / "scenarios/workzone_perturbed.toml", tmp_path, "--set", "output.parquet=false")
    assert code == 0 and s["collisions"] == 0
    fol = traj[traj["index"] > 1]
    paper = fol[fol["index"].isin(range(10, 101, 10))]["headway"]
    assert paper.min() >= 0.985 and paper.max() <= 1.015
    settled = fol[fol["time"] >= 20.0]["headway"]
    assert settled.min() >= 0.985 and settled.max() <= 1.015
    assert s["last_vehicle"]["max_speed_error"] < 0.3
    assert abs(s["last_vehicle"]["headway_final"] - 1.0) < 0.005
    # vehicle 3's largest error decays; it starts at 10 m and is below 1 cm within 20 s
    v3 = traj[traj["index"] == 3]
    delta = max_error(v3["e1"].to_numpy(), v3["e2"].to_numpy())
    t, ratio = decay_envelope_ratio(v3["time"].to_numpy(), delta)
    assert delta[0] == pytest.approx(10.0)
    assert delta[np.searchsorted(t, t[0] + 20.0)] < 0.01
    # Once |e1| = |e2| the branches alternate (a sliding mode): delta then decays at about half
    # the theorem's rate, and may even grow for a step; it stays below delta0*exp(-0.3 t).
    early = t <= t[0] + 30.0
    assert np.all(delta[early] <= delta[0] * np.exp(-0.3 * (t[early] - t[0])) + 1e-9)
    # First step, spacing branch, SUMO's Euler update x += v_new*dt: e2 shrinks by exactly
    # 1 - dt - dt^2/T per step (not exp(-dt)), so delta runs a little ahead of the envelope.
    dt, T = s["step_length"], s["time_headway"]
    assert delta[1] / delta[0] == pytest.approx(1 - dt - dt * dt / T, abs=1e-9)
    first_second = ratio[: int(1.0 / dt)]
    assert np.all((first_second <= 1.0 + 1e-9) & (first_second > 0.85))

"""Delay compensation, V2V and the figures after a collision, in real SUMO runs."""
from __future__ import annotations

import json

import pytest

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories

#: The realism of issue 16: a lagging, saturated actuator and a noisy sensor.
REAL = ["--set", "actuator.lag=0.5", "--set", "actuator.max_accel=2.5", "--set", "actuator.max_decel=6.0",
        "--set", "sensor.gap_noise=0.1", "--set", "sensor.speed_noise=0.05", "--set", "sensor.delay=0.3",
        "--set", "platoon.perturbations=[{vehicle = 3, dx = 5.0}]", "--set", "detectors.enabled=false"]


def band_after(run, t_from=20.0):
    traj = read_trajectories(run)
    h = traj[(traj["time"] >= t_from) & traj["headway"].notna()]["headway"]
    return float(h.min()), float(h.max()), traj


@pytest.mark.parametrize("compensation", ["none", "predictor"])
def test_predictor_holds_the_band_where_the_measured_law_swings(tmp_path, compensation):
    from conftest import SHORT

    out = tmp_path / compensation
    code = main(["run", str(SHORT), "--out", str(out), "--no-progress", *REAL,
                 "--set", f'sensor.compensation="{compensation}"'])
    lo, hi, traj = band_after(out)
    summary = json.loads((out / "summary.json").read_text())
    if compensation == "predictor":
        assert code == 0 and summary["collisions"] == 0
        assert 0.97 < lo and hi < 1.03                     # within 3 % of T = 1 s once the perturbation is gone
        assert set(traj["estimate"]) == {"none", "radar"}  # the leader has nobody ahead
    else:
        assert hi - lo > 0.2                                # 0.3 s of delay: the measured law swings by > 20 %


def test_v2v_with_bursty_loss_falls_back_to_the_radar(tmp_path):
    from conftest import SHORT

    out = tmp_path / "v2v"
    assert main(["run", str(SHORT), "--out", str(out), "--no-progress", *REAL,
                 "--set", 'sensor.compensation="predictor"', "--set", "v2v.enabled=true",
                 "--set", "v2v.loss_rate=0.2", "--set", "v2v.burst_length=3.0", "--set", "v2v.seed=4"]) == 0
    lo, hi, traj = band_after(out)
    followers = traj[traj["index"] > 1]["estimate"]
    share = float((followers == "v2v").mean())
    assert 0.4 < share < 0.95 and (followers == "radar").any()   # received most steps, lost in bursts
    assert 0.97 < lo and hi < 1.03


def test_figures_stop_at_the_first_collision_and_sumo_stays_off_the_terminal(write_scenario, tmp_path, capfd):
    sc = write_scenario({"platoon": {"vehicles": 3, "speed": 10.0, "time_headway": 0.6,
                                     "perturbations": [{"vehicle": 2, "dx": 0.0, "dv": 8.0}]},
                         "simulation": {"end": 20.0}})
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out), "--no-progress"]) == 1
    captured = capfd.readouterr()
    err = captured.err
    assert "figures above: up to t = " in captured.out
    summary = json.loads((out / "summary.json").read_text())
    until = summary["metrics_until"]
    assert until["reason"] == "first collision: platoon.2 hit platoon.1" and 0 < until["time"] < 2
    assert summary["min_gap"] > -1.0 and summary["headway_min"] > 0     # not the figures of vehicles passed through
    assert "collision with vehicle" not in err and summary["sumo_warnings"] >= 1
    assert "collision with vehicle 'platoon.1'" in (out / "sumo.log").read_text()

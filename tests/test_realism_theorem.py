"""Actuator saturation and lag as SUMO reports them; the check command's bounds against the paper."""
from __future__ import annotations

import json
import math

import numpy as np

from sumo_platoon.cli import main
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run import run_scenario
from sumo_platoon.io.trajectories import read_trajectories


def run(write_scenario, tmp_path, changes, name):
    path = write_scenario(changes | {"output": {"parquet": False}}, name=f"{name}.toml")
    summary = run_scenario(load_scenario(path), tmp_path / name, progress=False)
    traj = read_trajectories(tmp_path / name)
    return summary, traj


def applied_accel(traj, dt):
    """(v(t+dt) - v(t))/dt per vehicle from the speeds SUMO reports, with the law's command at t."""
    traj = traj.sort_values(["index", "time"])
    nxt = traj.groupby("index")["speed"].shift(-1)
    out = traj.assign(applied=(nxt - traj["speed"]) / dt).dropna(subset=["applied"])
    return out


def test_saturation_limits_the_speeds_sumo_reports(write_scenario, tmp_path):
    dt, hi, lo = 0.1, 1.0, 2.0
    summary, traj = run(write_scenario, tmp_path, {
        "simulation": {"step_length": dt, "end": 20.0},
        "platoon": {"vehicles": 4, "perturbations": [{"vehicle": 3, "dx": 8.0}]},
        "actuator": {"max_accel": hi, "max_decel": lo}}, "sat")
    a = applied_accel(traj, dt)
    assert a["applied"].max() <= hi + 1e-6
    assert a["applied"].min() >= -lo - 1e-6
    # the law asked for more, and SUMO shows the clipped value
    asked = a[a["accel"] > hi + 0.1]
    assert len(asked) > 0
    np.testing.assert_allclose(asked["applied"], hi, atol=1e-6)
    asked = a[a["accel"] < -lo - 0.1]
    assert len(asked) > 0
    np.testing.assert_allclose(asked["applied"], -lo, atol=1e-6)


def test_first_order_lag_in_the_speeds_sumo_reports(write_scenario, tmp_path):
    dt, tau = 0.1, 0.5
    summary, traj = run(write_scenario, tmp_path, {
        "simulation": {"step_length": dt, "end": 15.0},
        "platoon": {"vehicles": 3, "perturbations": [{"vehicle": 2, "dx": -5.0}]},
        "actuator": {"lag": tau}}, "lag")
    beta = 1 - math.exp(-dt / tau)
    for _, v in applied_accel(traj, dt).groupby("index"):
        a = v["applied"].to_numpy()
        c = v["accel"].to_numpy()
        prev = np.r_[0.0, a[:-1]]
        np.testing.assert_allclose(a, prev + (c - prev) * beta, atol=1e-6)
    v2 = applied_accel(traj, dt).query("index == 2")
    assert abs(v2["applied"].iloc[0]) < 0.5 * abs(v2["accel"].iloc[0])   # the lag holds the first step back


def test_check_bounds_equal_the_papers_formulas(write_scenario, capsys, tmp_path):
    """3 vehicles on the flat 20 m/s stretch, T = 1 s, ramp 200 m for 20 -> 10 m/s (M = 0.05 1/s),
    vehicle 2 one m/s too fast: dist = 1, delta = (0, 1, 0).

    Item 2: T*inf v_d / (max(2+T, 1+M)*(1+T)) = 10 / (3*2) = 1.6667.
    Item 3: vehicle 2, eq. (20): (2*20 + 2*1 + 0)/1 = 42 > eq. (18): (20+1)*0.05 + 1 = 2.05;
    vehicle 3, eq. (20): (40 + 0 + 1)/1 = 41; the leader, eq. (18): 20*0.05 = 1.  Bound 42.
    Spacing floor: T*inf v_d - (1+T)*max delta = 10 - 2 = 8.
    """
    path = write_scenario({"platoon": {"vehicles": 3, "leader_position": 300.0,
                                       "perturbations": [{"vehicle": 2, "dx": 0.0, "dv": -1.0}]},
                           "profile": {"ramp_length": 200.0}})
    # dv = -1 (SUMO refuses to insert above the lane limit): the same |delta|
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    lines = {ln.split("  ")[1].strip(): ln for ln in out.splitlines() if ln.startswith("  ") and "  " in ln[2:]}
    assert lines["Lipschitz M [1/s] < 1/T"].split()[-3:] == ["1", "0.05", "holds"]
    assert lines["dist(initial state, Gamma*) <= bound (item 2)"].split()[-3:] == ["1.667", "1", "holds"]
    assert lines["max |u| [m/s^2] <= eq. (18)/(20) (item 3)"].split()[-1] == "42"
    assert lines["min spacing - offset [m] >= floor (item 2)"].split()[-1] == "8"
    assert "warning" not in out
    # after a run: the observed figures beside the bounds, inside them
    run_dir = tmp_path / "checked"
    assert main(["run", str(path), "--out", str(run_dir), "--no-progress", "--end", "10"]) == 0
    capsys.readouterr()
    assert main(["check", str(path), "--run", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "VIOLATED" not in out and "not met" not in out and "fails" not in out and "observed" in out
    obs = json.loads((run_dir / "summary.json").read_text())["theorem"]["observed"]
    assert obs["max_abs_accel"] <= 42 and obs["min_spacing"] >= 8


def test_outside_the_bound_runs_with_a_warning(write_scenario, capsys):
    path = write_scenario({"platoon": {"vehicles": 3, "perturbations": [{"vehicle": 2, "dx": 5.0}]},
                           "actuator": {"max_accel": 2.5, "max_decel": 6.0}})
    assert main(["check", str(path), "--strict"]) == 0    # a hypothesis not met is no failure
    out = capsys.readouterr().out
    assert "not met" in out and "VIOLATED" not in out
    assert "beyond the non-collision bound" in out and "(item 2)" in out
    assert "exceeds the actuator limits" in out


def test_bad_law_key_is_a_one_line_error(write_scenario, capsys):
    path = write_scenario({"controller": {"speed_law": "cubic"}})
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "[controller].speed_law" in err and '"tanh"' in err and "Traceback" not in err


def test_check_and_run_compute_the_theorem_the_same_way(write_scenario, capsys, tmp_path):
    """The theorem's table of ``check`` and the one a run's summary holds are the same, whoever drives: gains and an
    actuator model, a user's law (the theorem is the paper's law's), one of SUMO's models."""
    from sumo_platoon.cli import format_guarantees

    kick = {"platoon": {"vehicles": 6, "perturbations": [{"vehicle": 3, "dx": 5.0}]}}
    for name, changes in (("gains", {"controller": {"speed_gain": 2.0, "spacing_gain": 0.5},
                                     "actuator": {"max_decel": 6.0}}),
                          ("law", {"controller": {"law": "sumo_platoon.control.laws:linear_acc", "speed_gain": 4.0,
                                                  "spacing_gain": 4.0}}),
                          ("krauss", {"controller": {"model": "krauss", "speed_gain": 4.0}})):
        path = write_scenario(kick | changes | {"simulation": {"end": 5.0}, "detectors": {"enabled": False}},
                              name=f"{name}.toml")
        capsys.readouterr()
        assert main(["check", str(path)]) == 0
        printed = capsys.readouterr().out
        assert main(["run", str(path), "--out", str(tmp_path / name), "--no-progress"]) == 0
        theorem = json.loads((tmp_path / name / "summary.json").read_text())["theorem"]
        theorem.pop("observed")
        assert format_guarantees(theorem) in printed, name

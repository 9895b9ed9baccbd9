"""What a run checks so that its folder never says more than it knows: non-finite values, SUMO's limits
and reasons, broken SUMO outputs."""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from sumo_platoon.cli import main
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run.hooks import RunHook, default_hooks
from sumo_platoon.sumo.run import non_finite, run_scenario

from conftest import dump_toml
from processes import one_run
from sumo_platoon.io.trajectories import read_trajectories


def state(x, speed, accel, command):
    return SimpleNamespace(time=3.2, ids=np.array(["p.1", "p.2", "p.3"], dtype=object), x=np.array(x, float),
                           speed=np.array(speed, float), feedback=SimpleNamespace(accel=np.array(accel, float)),
                           command_speed=np.array(command, float))


def test_non_finite_names_the_first_vehicle_and_the_time():
    fine = state([100, 80, 60], [20, 20, 20], [0, 0.1, -0.1], [20, 20.01, 19.99])
    assert non_finite(fine, commanded=True) is None
    bad = state([100, 80, 60], [20, 20, 20], [0, np.nan, -np.inf], [20, np.nan, 0])
    msg = non_finite(bad, commanded=True)
    assert msg.startswith("the acceleration of vehicle p.2 is nan at t = 3.20 s (2 vehicle(s) in all)")
    # a SUMO model's platoon commands nothing: its NaN command is no fault
    assert non_finite(state([100, 80, 60], [20, 20, 20], [0, 0, 0], [np.nan] * 3), commanded=False) is None
    # large but finite values whose sum overflows are no fault either
    huge = state([1e308, 1e308, 1e308], [20, 20, 20], [0, 0, 0], [20, 20, 20])
    assert non_finite(huge, commanded=True) is None


class PoisonProfile(RunHook):
    """Makes v_d(x) NaN once the run has started: the law's command for the leader is then NaN."""

    def after_step(self, p, kernel, st):
        if kernel.time() >= 2.0:
            profile = p.platoons[0].profile
            object.__setattr__(profile, "knots_v", np.full_like(profile.knots_v, np.nan))


def test_a_non_finite_command_stops_the_run_as_failed(write_scenario, tmp_path):
    out = tmp_path / "run"
    s = run_scenario(load_scenario(write_scenario()), out, progress=False, hooks=[*default_hooks(), PoisonProfile()])
    assert (s["status"], s["reason"], s["phase"]) == ("failed", "non_finite", "loop")
    assert s["cause"].startswith("the acceleration of vehicle platoon.1 is nan at t = 2.")
    one_run(out)
    traj = read_trajectories(out)
    assert np.isfinite(traj["accel"]).all() and traj["time"].max() < 2.2   # the bad step is not logged


def long_straight(tmp_path, speed_limit: float) -> dict:
    (tmp_path / "s.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="20000" y="0"/>'
                                        '<node id="c" x="30000" y="0"/></nodes>')
    (tmp_path / "s.edg.xml").write_text(f'<edges><edge id="up" from="a" to="b" numLanes="1" speed="{speed_limit}"/>'
                                        f'<edge id="down" from="b" to="c" numLanes="1" speed="{speed_limit}"/></edges>')
    return {"simulation": {"end": 5.0}, "network": {"nodes": str(tmp_path / "s.nod.xml"),
                                                    "edges": str(tmp_path / "s.edg.xml")},
            "route": {"edges": ["up", "down"]},
            "platoon": {"vehicles": 5, "time_headway": 1.0, "leader_position": 10000.0},
            "detectors": {"enabled": False}}


@pytest.mark.parametrize("limit, speed", [(150.0, None), (20.0, 130.0)])
def test_the_vtype_max_speed_follows_the_scenario(tmp_path, limit, speed):
    """A lane limit or an initial speed above 100 m/s (the paper vType's old fixed maxSpeed) runs."""
    data = long_straight(tmp_path, limit)
    if speed is not None:
        data["platoon"]["speed"] = speed
    path = tmp_path / "fast.toml"
    path.write_text(dump_toml(data))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    top = max(limit, speed or 0)
    assert f'maxSpeed="{2 * top}"' in (out / "platoon.rou.xml").read_text()
    traj = read_trajectories(out)
    assert traj[traj["time"] == traj["time"].min()]["speed"].iloc[0] == pytest.approx(top)
    assert one_run(out)["status"] == "completed"


def test_sumos_own_reason_is_in_the_cause(write_scenario, tmp_path):
    bad = tmp_path / "stops.add.xml"
    bad.write_text('<additional><busStop id="s" lane="nowhere_0" startPos="10" endPos="30"/></additional>')
    out = tmp_path / "run"
    code = main(["run", str(write_scenario({"traffic": {"additional": [str(bad)]}})), "--out", str(out),
                 "--no-progress"])
    assert code == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("failed", "sumo_error", "insertion")
    assert "nowhere_0" in s["cause"]


def test_a_detector_output_broken_midway_is_an_error_not_silence(write_scenario, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(write_scenario({"simulation": {"end": 40.0}})), "--out", str(out), "--no-progress"]) == 0
    path = out / "e1_instant.xml"
    lines = path.read_text().splitlines(keepends=True)
    cut = len(lines) // 2
    path.write_text("".join(lines[:cut]) + '    <instantOut id="a&b"/>\n' + "".join(lines[cut:]))
    capsys.readouterr()
    assert main(["validate", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"e1_instant.xml: SUMO's output is not well-formed XML at line {cut + 1}" in err[0]
    # a file merely cut short (a run that stopped) still gives what it holds
    path.write_text("".join(lines[:cut]))
    assert main(["validate", str(out)]) in (0, 1)
    assert "validation" in json.loads((out / "summary.json").read_text())

"""Automated vehicles in traffic ([automation]): SUMO itself at share 0, the paper's flow inside platoons of a
stream, mixed traffic without a collision, and bad input refused before SUMO starts."""
from __future__ import annotations

import json
import re
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]
STREAM = ROOT / "scenarios" / "workzone_stream.toml"
MIXED = ROOT / "scenarios" / "motorway_mixed.toml"


def run(scenario: Path, out: Path, *sets: str) -> dict:
    args = ["run", str(scenario), "--out", str(out), "--no-progress", "--force"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text())


def fcd_body(path: Path) -> bytes:
    """An fcd-output without its header (the configuration it names differs between libsumo and sumo)."""
    text = path.read_bytes()
    return text[text.index(b"<timestep"):]


def test_at_share_0_every_vehicle_drives_exactly_as_in_plain_sumo(tmp_path):
    out = tmp_path / "share0"
    s = run(MIXED, out, "automation.share=0", 'output.fcd="all"', "simulation.end=120.0", "detectors.enabled=false")
    assert s["automation"]["vehicles"] == 0 and s["automation"]["human_vehicles"] > 100
    plain = tmp_path / "plain"
    plain.mkdir()
    cmd = shlex.split((out / "sumo_command.txt").read_text())
    for opt in ("--fcd-output", "--tripinfo-output", "--collision-output", "--log"):
        cmd[cmd.index(opt) + 1] = str(plain / Path(cmd[cmd.index(opt) + 1]).name)
    subprocess.run(cmd, check=True, capture_output=True, cwd=out)
    assert fcd_body(out / "fcd.xml") == fcd_body(plain / "fcd.xml")


@pytest.mark.slow
def test_a_stream_of_automated_vehicles_keeps_the_papers_flow_inside_its_platoons(tmp_path):
    """1800 veh/h on the paper's road: inside platoons the zone's loop sees headways within [0.98, 1.04] T and
    q = 1/T within 2 %."""
    s = run(STREAM, tmp_path / "stream", "simulation.end=700.0")
    auto = s["automation"]
    assert s["collisions"] == 0 and auto["human_vehicles"] == 0
    assert auto["largest_platoon"] <= auto["max_size"] == 10 and auto["platoons_formed"] >= 10
    v = pd.read_csv(tmp_path / "stream" / "validation.csv").set_index("detector")
    zone = v.loc["zone"]
    assert zone["inside"] >= 100
    assert 0.98 <= zone["inside_headway_min"] and zone["inside_headway_max"] <= 1.04
    assert abs(zone["inside_flow_err"]) <= 0.02 and zone["verdict"] == "holds"
    assert v.loc["zone_area", "verdict"] == "not applicable"
    assert auto["max_speed_over_limit"] <= 2.0 + 0.05        # the catch-up cap: v_d + 2 m/s


def _with_platoon(text: str) -> str:
    """workzone_stream.toml with a platoon of 10 ahead of the stream (paths made absolute)."""
    text = text.replace('"networks/', f'"{ROOT}/scenarios/networks/').replace('"traffic/', f'"{ROOT}/scenarios/traffic/')
    platoon = ('[platoon]\nvehicles = 10\ntime_headway = 1.0\nleader_position = 300.0\nlane = 0\n'
               'vehicle_length = 5.0\n\n[controller]\nmodel = "paper"\n\n')
    return text.replace("\n[automation]\n", "\n" + platoon + "[automation]\n", 1)


@pytest.mark.slow
def test_a_scenario_platoon_and_automated_traffic_step_as_one_fleet(tmp_path):
    """One fleet, both kinds of row: the platoon drives exactly as it does ahead of human drivers (the stream
    stays behind it on the one lane), and the first automated vehicle follows the platoon's last member."""
    both = _with_platoon(STREAM.read_text())
    alone = re.sub(r"\n\[automation\]\n.*?(?=\n\[)", "\n", both, count=1, flags=re.S)
    assert "[automation]" not in alone.split("[platoon]")[1]
    for name, text in (("both", both), ("alone", alone)):
        (tmp_path / f"{name}.toml").write_text(text)
        run(tmp_path / f"{name}.toml", tmp_path / name, "simulation.end=100")
    a, b = (read_trajectories(tmp_path / n) for n in ("both", "alone"))
    mine = [t[t["vehicle"].str.startswith("platoon.")].reset_index(drop=True) for t in (a, b)]
    assert len(mine[0]) == 10 * 999   # the steps at 0.1 ... 99.9 s
    pd.testing.assert_frame_equal(mine[0][["time", "vehicle", "x", "speed", "accel", "e1", "e2"]],
                                  mine[1][["time", "vehicle", "x", "speed", "accel", "e1", "e2"]])
    vehicles = pd.read_csv(tmp_path / "both" / "vehicles.csv").set_index("vehicle")
    assert vehicles.loc["platoon.10", "platoon"] == "platoon" and vehicles.loc["stream.0", "platoon"] == "automated"
    assert np.isfinite(vehicles.loc["stream.0", "gap_min_m"])   # it saw the platoon's last member ahead
    assert (a["vehicle"] == "stream.0").any()


def test_a_scenario_platoon_arrives_while_automated_vehicles_drive_on(tmp_path):
    """The platoon starts 300 m before its route's end and arrives while the stream's automated vehicles drive: the
    fleet's layout is formed with no platoon row and those vehicles' rows after it (this raised numpy's broadcast
    error of the members' lengths ahead, and the run failed)."""
    text = _with_platoon(STREAM.read_text()).replace("leader_position = 300.0", "leader_position = 7200.0", 1)
    (tmp_path / "near_end.toml").write_text(text)
    s = run(tmp_path / "near_end.toml", tmp_path / "run", "simulation.end=60")
    assert s["status"] == "completed" and s["collisions"] == 0
    trips = (tmp_path / "run" / "tripinfo.xml").read_text()
    arrivals = [float(t) for t in re.findall(r'<tripinfo id="platoon\.\d+"[^>]*\barrival="([\d.]+)"', trips)]
    assert len(arrivals) == 10 and max(arrivals) < 50.0   # every member arrived, well before the end
    traj = read_trajectories(tmp_path / "run")
    after = traj[(traj["time"] > max(arrivals)) & traj["vehicle"].str.startswith("stream.")]
    assert after.groupby("time")["vehicle"].nunique().min() >= 3   # and at least three automated ones drove on


@pytest.mark.slow
def test_mixed_traffic_through_a_lane_closure_has_no_collision(tmp_path):
    s = run(MIXED, tmp_path / "mixed", "automation.share=0.5", "simulation.end=400.0")
    auto = s["automation"]
    assert s["status"] == "completed" and s["collisions"] == 0 and s["sumo_warnings"] == 0
    assert auto["vehicles"] > 50 and auto["human_vehicles"] > 50
    assert auto["largest_platoon"] <= 10
    assert auto["hardest_braking"] <= 4.5 + 1e-6            # the safety cap's braking at most
    assert auto["max_speed_over_limit"] <= 2.0 + 0.1
    events = pd.read_csv(tmp_path / "mixed" / "platoons.csv")
    assert set(events["event"]) <= {"enter", "join", "split", "refused", "leave"}
    assert (events["event"] == "enter").sum() == auto["vehicles"]
    assert (events["reason"] == "cut-in").sum() == auto["cut_ins"]
    v = pd.read_csv(tmp_path / "mixed" / "validation.csv")
    assert set(v["verdict"]) == {"not applicable"}            # mixed traffic: reported, not judged
    traj = read_trajectories(tmp_path / "mixed", ["vehicle", "platoon", "index"])
    assert traj["platoon"].min() >= 1 and traj["index"].max() <= 10


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


MOTORWAY = f"""
[simulation]
end = 20.0
[network]
nodes = "{ROOT / 'scenarios/networks/motorway3.nod.xml'}"
edges = "{ROOT / 'scenarios/networks/motorway3_closure.edg.xml'}"
[route]
edges = ["approach", "zone", "exit"]
[traffic]
routes = ["{ROOT / 'scenarios/traffic/motorway3_demand.rou.xml'}"]
"""


@pytest.mark.parametrize("table, message", [
    ('vtypes = ["bus"]', r"\[automation\]\.vtypes: no vType 'bus' in the scenario's route files \(they define car, truck\)"),
    ('flows = ["lorries"]', r"\[automation\]\.flows: no flow 'lorries' in the scenario's route files \(flows: cars, trucks\)"),
    ("share = 1.5", r"\[automation\]\.share: must be between 0.0 and 1.0, got 1.5"),
    ("seed = 3", r"\[automation\]: say which vehicles the law drives"),
])
def test_bad_automation_input_is_one_line_and_exit_2(tmp_path, capsys, table, message):
    path = write(tmp_path, MOTORWAY + "[automation]\n" + table + "\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and re.search(message, err[0]), err
    assert not (tmp_path / "out").exists()


def test_a_law_of_ones_own_drives_the_automated_vehicles(tmp_path, monkeypatch):
    """[controller] law drives [automation]: called for the members with T and for the heads with head_headway,
    inside the guard and the caps; the errors logged stay the paper's."""
    monkeypatch.setenv("LAW_CALLS", str(tmp_path / "calls.txt"))
    text = MOTORWAY.replace("end = 20.0", "end = 90.0") + (
        '[automation]\nvtypes = ["car"]\ntime_headway = 1.2\nhead_headway = 2.5\n'
        '[controller]\nlaw = "laws_for_tests:recorded_acc"\n[detectors]\nenabled = false\n')
    s = run(write(tmp_path, text), tmp_path / "out")
    auto = s["automation"]
    assert s["status"] == "completed" and s["law"] == "laws_for_tests:recorded_acc" and s["collisions"] == 0
    assert auto["vehicles"] > 20 and auto["platoons_formed"] >= 1
    calls = [line.split() for line in (tmp_path / "calls.txt").read_text().splitlines()]
    assert {float(t) for t, _ in calls} == {1.2, 2.5}
    traj = read_trajectories(tmp_path / "out")
    steps = traj.groupby("time").size()
    assert sum(int(n) for _, n in calls) == steps.sum()   # every vehicle of every step, once
    assert (traj["accel"] <= 2.6 + 1e-9).all()                     # [automation] max_accel bounds the law
    assert (traj["mode"] == "spacing").any() and (traj["mode"] == "speed").any()
    np.testing.assert_allclose(traj["e1"], traj["speed"] - traj["v_desired"], atol=1e-9)


def test_a_platoons_vtype_cannot_be_automated_too(tmp_path, capsys):
    text = MOTORWAY + ('[automation]\nvtypes = ["platoon_type"]\n[platoon]\nvehicles = 3\ntime_headway = 1.0\n'
                       'leader_position = 100.0\nlane = 1\n')
    assert main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "out")]) == 2
    assert "'platoon_type' is a platoon's vType" in capsys.readouterr().err


def test_a_route_that_gives_no_v_d_is_refused_before_sumo_starts(tmp_path, capsys):
    # a 10 m ramp for a drop of 11 m/s: M = 1.1 1/s, not below 1/T
    text = MOTORWAY + '[automation]\nvtypes = ["car"]\n[profile]\nramp_length = 10.0\n'
    assert main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "is not below 1/T" in err


def test_check_of_automated_traffic_gives_the_theorem_for_its_route(capsys):
    assert main(["check", str(MIXED)]) == 0
    out = capsys.readouterr().out
    assert "Lipschitz M [1/s] < 1/T" in out and "dist(initial state, Gamma*) <= bound (item 2)" in out


#: The motorway with its demand and [automation], and no [route]: every automated vehicle drives its own route.
NO_ROUTE = MOTORWAY.replace('[route]\nedges = ["approach", "zone", "exit"]\n', "") + (
    '[automation]\nvtypes = ["car"]\nshare = 0.3\n')


def test_automated_traffic_needs_no_route_and_places_its_detectors_on_edges(tmp_path, capsys):
    detectors = ('[detectors]\nlist = [{ edge = "approach", lane = 1, position = 500.0, id = "loop" },\n'
                 '        { edge = "approach", lane = 2, position = 300.0, kind = "E2", length = 40.0 }]\n')
    path = write(tmp_path, NO_ROUTE.replace("end = 20.0", "end = 60.0") + detectors)
    assert main(["check", str(path)]) == 0
    assert "Lipschitz M [1/s] < 1/T" in capsys.readouterr().out   # the theorem of the automated vehicles' route
    s = run(path, tmp_path / "out")
    assert s["status"] == "completed" and s["automation"]["vehicles"] > 0
    layout = json.loads((tmp_path / "out" / "detectors.json").read_text())
    placed = {d["id"]: (d["lane"], d["pos"], d["end_pos"]) for d in layout["detectors"]}
    assert placed == {"loop": ("approach_1", 500.0, 500.0), "e2_2": ("approach_2", 300.0, 340.0)}
    v = pd.read_csv(tmp_path / "out" / "validation.csv")
    assert list(v["detector"]) == ["loop", "e2_2"] and (v["vehicles"] > 0).all()


@pytest.mark.parametrize("detectors, message", [
    ("", r"\[detectors\]: a scenario without \[route\] has no route to place the default detectors on"),
    ('[detectors]\nlist = [{ position = 100.0 }]\n', r"\[detectors\]\.list\[0\]\.edge: missing; a scenario "
                                                     r"without \[route\] places each detector on an edge"),
    ('[detectors]\nlist = [{ edge = "nowhere", position = 100.0 }]\n',
     r"\[detectors\]\.list\[0\]\.edge: 'nowhere' is not an edge of the network"),
    ('[detectors]\nlist = [{ edge = "zone", lane = 7, position = 100.0 }]\n',
     r"\[detectors\]\.list\[0\]\.lane: edge 'zone' has \d lane\(s\), so there is no lane 7"),
    ('[detectors]\nlist = [{ edge = "zone", position = 1e6 }]\n',
     r"\[detectors\]\.list\[0\]\.position: must lie on lane 'zone_0', 0 \.\. [0-9.]+ m, got 1e\+06"),
])
def test_detectors_without_a_route_need_their_own_edge(tmp_path, capsys, detectors, message):
    path = write(tmp_path, NO_ROUTE + detectors)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and re.search(message, err[0]), err
    assert not (tmp_path / "out").exists()


def test_a_platoon_still_needs_its_route(tmp_path, capsys):
    text = NO_ROUTE.replace('vtypes = ["car"]\nshare = 0.3\n', 'vtypes = ["car"]\n') + (
        "[platoon]\nvehicles = 3\ntime_headway = 1.0\nleader_position = 100.0\n")
    assert main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "out")]) == 2
    assert "[route].edges: missing; required: edge ids in driving order" in capsys.readouterr().err

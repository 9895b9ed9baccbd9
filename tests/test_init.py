"""`sumo-platoon init`: a road and a scenario that run as written, with the start worked out."""
from __future__ import annotations

import subprocess
import sys
import tomllib

import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.scenario import load_scenario
from sumo_platoon.scenario.starter import (REAR_MARGIN, Section, StarterError, StarterRoad, parse_section, plan,
                                           starter_files)


def test_leader_position_is_the_platoon_behind_it():
    # 10 vehicles, T = 1.2 s at 25 m/s, 4.5 m long: 9*1.2*25 + 4.5 + 10 = 284.5 m
    p = plan(StarterRoad((Section(25.0), Section(12.5)), vehicles=10, time_headway=1.2, vehicle_length=4.5))
    assert p.leader_position == pytest.approx(9 * 1.2 * 25 + 4.5 + REAR_MARGIN)
    # the last vehicle's rear is REAR_MARGIN after the road's start, on the target curve of 25 m/s
    assert p.leader_position - 9 * 1.2 * 25 - 4.5 == pytest.approx(REAR_MARGIN)


def test_the_ramp_keeps_T_times_M_at_the_papers_value():
    # a 20 -> 10 m/s drop with T = 1.5 s: 10 m/s * 1.5 s / 0.02 = 750 m; with T = 0.5 s the schema's 500 m
    assert plan(StarterRoad((Section(20.0), Section(10.0)), 5, 1.5)).ramp_length == 750.0
    assert plan(StarterRoad((Section(20.0), Section(10.0)), 5, 0.5)).ramp_length == 500.0
    p = plan(StarterRoad((Section(20.0), Section(10.0)), 5, 1.0, ramp_length=200.0))
    assert p.ramp_length == 200.0 and p.profile.lipschitz == pytest.approx(0.05)


def test_the_first_section_holds_platoon_detectors_and_ramp():
    # leader at 9*1*20 + 5 + 10 = 195 m, then max(100, 10*T*v) = 200 m for the detectors, then the 500 m ramp
    p = plan(StarterRoad((Section(20.0), Section(10.0), Section(20.0)), 10, 1.0))
    assert p.lengths[0] == 900.0
    with pytest.raises(StarterError, match=r"section 1 \(20 m/s\) is 800 m long but needs at least 895 m"):
        plan(StarterRoad((Section(20.0, 800.0), Section(10.0)), 10, 1.0))


def test_the_files_load_as_a_scenario(tmp_path):
    files = starter_files(StarterRoad((Section(30.0), Section(20.0, 1500.0), Section(30.0)), 8, 1.5, lanes=3,
                                      lane=2))
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    sc = load_scenario(tmp_path / "scenario.toml")
    assert sc.platoons[0].lane == 2 and sc.platoons[0].vehicles == 8
    assert sc.route.edges == ("s1", "s2", "s3")
    assert 'numLanes="3"' in files["road.edg.xml"] and 'speed="20.0"' in files["road.edg.xml"]
    # the header says how to write the files again
    assert tomllib.loads(files["scenario.toml"])["platoon"]["leader_position"] == 7 * 1.5 * 30 + 5 + REAR_MARGIN


@pytest.mark.parametrize("text, message", [("fast", "SPEED or SPEED:LENGTH"), ("0", "must be a number > 0"),
                                           ("20:-5", "length must be a number > 0")])
def test_a_bad_section_is_one_line(text, message):
    with pytest.raises(StarterError, match=message):
        parse_section(text)


def test_init_refuses_to_overwrite_without_force(tmp_path, capsys):
    assert main(["init", str(tmp_path)]) == 0
    assert main(["init", str(tmp_path), "--vehicles", "4"]) == 2
    assert "--force overwrites" in capsys.readouterr().err
    assert main(["init", str(tmp_path), "--vehicles", "4", "--force"]) == 0
    assert "vehicles = 4" in (tmp_path / "scenario.toml").read_text()


def test_init_errors_are_one_line(tmp_path, capsys):
    assert main(["init", str(tmp_path), "--lanes", "2", "--lane", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: init: --lane 2: the road has lanes 0 to 1 (0 is the rightmost)"]


#: Three starter roads: lanes, speed limits and headways all different.
ROADS = {
    "one lane, 20-10-20 m/s, T = 1 s": ["--vehicles", "10"],
    "three lanes (platoon on lane 1), 30-20-30 m/s, T = 1.5 s": ["--lanes", "3", "--lane", "1", "--limits", "30",
                                                                  "20", "30", "--vehicles", "8", "--headway", "1.5"],
    "two lanes, 25-15-25-20 m/s, T = 0.8 s": ["--lanes", "2", "--limits", "25", "15:1500", "25", "20",
                                             "--vehicles", "12", "--headway", "0.8"],
}


def sumo_platoon(*args, cwd):
    return subprocess.run([sys.executable, "-m", "sumo_platoon", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ROADS))
def test_init_run_validate(tmp_path, name):
    made = sumo_platoon("init", "road", *ROADS[name], cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    ran = sumo_platoon("run", "road/scenario.toml", "--out", "road/run", "--no-progress", "--strict", cwd=tmp_path)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    checked = sumo_platoon("validate", "road/run", "--strict", cwd=tmp_path)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "detectors: holds" in checked.stdout or "detectors: predicted" in checked.stdout, checked.stdout
    sc = load_scenario(tmp_path / "road" / "scenario.toml")
    T = sc.platoons[0].time_headway
    vehicles = pd.read_csv(tmp_path / "road" / "run" / "vehicles.csv")
    followers = vehicles.iloc[1:]
    # the paper's band, [0.98, 1.04] T
    assert followers["headway_min"].min() > 0.98 * T and followers["headway_max"].max() < 1.04 * T
    trajectories = pd.read_parquet(tmp_path / "road" / "run" / "trajectories.parquet", columns=["lane", "index"])
    assert set(trajectories["lane"]) == {sc.platoons[0].lane}

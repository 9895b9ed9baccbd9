"""Bad scenario files: one clear line per problem, exit status 2, no traceback."""
import subprocess
import sys

import pytest

from sumo_platoon.cli import main


def errors_of(capsys, scenario, tmp_path):
    code = main(["run", str(scenario), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize("changes, expected", [
    ({"platoon": {"time_headway": None}}, "[platoon].time_headway: missing"),
    ({"platoon": {"vehicles": "ten"}}, "[platoon].vehicles: must be an integer, got 'ten'"),
    ({"platoon": {"time_headway": -1.0}}, "[platoon].time_headway: must be a finite number > 0 [s], got -1.0"),
    ({"simulation": {"step_length": 0}}, "[simulation].step_length: must be a number > 0 and <= 60 [s], got 0.0"),
    ({"simulation": {"integrator": "rk4"}}, '[simulation].integrator: must be one of "euler", "ballistic"'),
    ({"route": {"edges": ["up", "nowhere"]}}, "edge 'nowhere' is not in the network"),
    ({"route": {"edges": ["up", "down"]}}, "route is not connected"),
    ({"platoon": {"lane": 1}}, "lane 1 does not exist"),
    ({"platoon": {"vehicles": 60}}, "[platoon]: the last vehicle's rear is"),
    ({"platoon": {"leader_position": 99999.0}}, "beyond the route's end"),
    ({"platoon": {"time_headwy": 1.0}}, "[platoon].time_headwy: unknown key (did you mean 'time_headway'?)"),
    ({"profile": {"ramp_length": 5.0}}, "[profile].ramp_length: speed profile slope M = 2 1/s is not below 1/T"),
    ({"platoon": {"perturbations": [{"vehicle": 11, "dx": 1.0}]}}, "perturbations[0].vehicle: must name a vehicle 1..10"),
    ({"network": {"nodes": "missing.nod.xml"}}, "[network].nodes: file not found"),
])
def test_bad_scenario(write_scenario, tmp_path, capsys, changes, expected):
    code, err = errors_of(capsys, write_scenario(changes), tmp_path)
    assert code == 2
    assert any(expected in line for line in err), err
    assert not any("Traceback" in line for line in err)
    assert all(line.startswith("error: ") and "scenario.toml" in line for line in err)


def test_all_problems_reported_at_once(write_scenario, tmp_path, capsys):
    sc = write_scenario({"platoon": {"time_headway": 0.0, "vehicles": 0}, "simulation": {"seed": "x"}})
    code, err = errors_of(capsys, sc, tmp_path)
    assert code == 2 and len(err) == 3


def test_not_toml(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[platoon\nvehicles = 3\n")
    code, err = errors_of(capsys, bad, tmp_path)
    assert code == 2 and "not valid TOML" in err[0] and str(bad) in err[0]


def test_missing_file(tmp_path, capsys):
    code, err = errors_of(capsys, tmp_path / "nope.toml", tmp_path)
    assert code == 2 and "scenario file not found" in err[0]


def test_exit_status_from_the_shell(write_scenario, tmp_path):
    sc = write_scenario({"platoon": {"time_headway": -2.0}})
    proc = subprocess.run([sys.executable, "-m", "sumo_platoon", "run", str(sc), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "time_headway" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "o" / "summary.json").exists()

"""Bad scenario files: one clear line per problem, exit status 2, no traceback.

The cases live in ``tests/bad_inputs.py``, which prints them as a table (``python tests/bad_inputs.py``).
"""
import subprocess
import sys

import pytest

from sumo_platoon.cli import main

import bad_inputs
from conftest import SHORT


@pytest.mark.parametrize("kind, change, expected", bad_inputs.CASES, ids=[c[0] for c in bad_inputs.CASES])
def test_bad_input(tmp_path, kind, change, expected):
    code, err = bad_inputs.run_case(change, tmp_path)
    assert code == 2, err
    assert any(expected in line for line in err), err
    assert all(line.startswith(("error: ", "sumo-platoon: error: ")) for line in err), err
    assert any(bad_inputs.names_of(change) in line for line in err), err
    assert not (tmp_path / "out" / "summary.json").exists()
    assert not list(tmp_path.glob(".*.staging-*")) and not list(tmp_path.glob(".*.lock"))


def test_at_least_25_kinds():
    assert len({c[0] for c in bad_inputs.CASES}) >= 25


def test_all_problems_reported_at_once(write_scenario, tmp_path, capsys):
    sc = write_scenario({"platoon": {"time_headway": 0.0, "vehicles": 0}, "simulation": {"seed": "x"}})
    code = main(["run", str(sc), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 3


def test_exit_status_from_the_shell(write_scenario, tmp_path):
    sc = write_scenario({"platoon": {"time_headway": -2.0}})
    proc = subprocess.run([sys.executable, "-m", "sumo_platoon", "run", str(sc), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "time_headway" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.parametrize("value", ["0\x1e0", "a\nb", "tab\there"])
def test_a_control_character_in_a_value_stays_in_one_error_line(tmp_path, capsys, value):
    # found by test_fuzz: '\x1e' is a line break for str.splitlines, so the error was two lines
    code = main(["run", str(SHORT),
                 "--out", str(tmp_path / "out"), "--no-progress", "--set", f"network.edges={value}"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith("error: "), repr(err)
    assert value.encode("unicode_escape").decode("ascii") in err

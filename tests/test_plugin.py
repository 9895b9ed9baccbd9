"""The controller as a plugin: traci in a user's own loop gives the run's trajectories."""
from __future__ import annotations

import pytest
import subprocess
import sys
from pathlib import Path

import pandas as pd

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_traci_user_script_matches_the_run(write_scenario, tmp_path):
    scenario = write_scenario({"platoon": {"vehicles": 6}, "simulation": {"end": 40.0}})
    run = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(run), "--no-progress"]) == 0
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "plugin_example.py"), str(run)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip().splitlines()[-1]
    rows = len(read_trajectories(run))
    assert f"rows compared: {rows} of {rows}" in line
    dx = float(line.split("max |dx| = ")[1].split()[0])
    dv = float(line.split("max |dv| = ")[1].split()[0])
    assert dx < 1e-9 and dv < 1e-9


@pytest.mark.slow
def test_traci_backend_run_matches_libsumo(write_scenario, tmp_path):
    scenario = write_scenario({"platoon": {"vehicles": 4}, "simulation": {"end": 20.0}})
    assert main(["run", str(scenario), "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    assert main(["run", str(scenario), "--out", str(tmp_path / "b"), "--no-progress", "--backend", "traci"]) == 0
    a = read_trajectories(tmp_path / "a")
    b = read_trajectories(tmp_path / "b")
    pd.testing.assert_frame_equal(a, b, check_exact=False, atol=1e-9, rtol=0)

"""Sweeps: real SUMO cases in their own processes, serially, in parallel and on a real Dask cluster."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.experiments.sweep import load_sweep

from conftest import SHORT
from sumo_platoon.io.trajectories import read_trajectories

#: Columns that measure the machine, not the run.
TIMING = ["wall_seconds", "step_seconds", "run_dir"]


def write_sweep(path, grid: dict, fixed: dict | None = None, scenario=SHORT) -> str:
    lines = [f'scenario = "{scenario}"', "[set]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in (fixed or {"simulation.end": 20.0}).items()]
    lines.append("[grid]")
    lines += [f"{k} = {json.dumps(v)}" for k, v in grid.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


def metrics(folder) -> pd.DataFrame:
    frame = pd.read_parquet(folder / "sweep.parquet")
    return frame.drop(columns=TIMING).sort_values("case").reset_index(drop=True)


@pytest.mark.slow
def test_dask_cluster_gives_the_serial_metrics(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    sweep = write_sweep(tmp_path / "sweep.toml",
                        {"platoon.time_headway": [0.9, 1.2], "profile.ramp_length": [150.0, 300.0]},
                        {"simulation.end": 60.0})
    assert main(["sweep", sweep, "--out", str(tmp_path / "serial"), "--workers", "1", "--no-progress"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        assert main(["sweep", sweep, "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address, "--no-progress"]) == 0
    serial, dask = metrics(tmp_path / "serial"), metrics(tmp_path / "dask")
    assert len(serial) == 4 and (serial["status"] == "completed").all()
    # the cases really differ (the sweep is not running one scenario four times) ...
    assert serial["max_speed_error"].nunique() == 4
    assert sorted(serial["platoon.time_headway"].unique()) == [0.9, 1.2]
    # ... and the cluster reproduces every metric of the serial run exactly
    pd.testing.assert_frame_equal(serial, dask)
    for run_dir in pd.read_parquet(tmp_path / "dask" / "sweep.parquet")["run_dir"]:
        assert json.loads((tmp_path / "dask" / "cases" / run_dir.rsplit("/", 1)[-1] / "summary.json")
                          .read_text())["status"] == "completed"


@pytest.mark.slow
def test_failing_case_is_recorded_and_rerun_skips_finished(tmp_path, capsys):
    # ramp_length = 0 turns the speed drop into a step: the case's scenario is refused in its process
    sweep = write_sweep(tmp_path / "sweep.toml", {"profile.ramp_length": [0.0, 200.0, 400.0]})
    out = tmp_path / "out"
    assert main(["sweep", sweep, "--out", str(out), "--workers", "2", "--no-progress"]) == 1
    assert "ramp_length" in capsys.readouterr().out
    table = pd.read_parquet(out / "sweep.parquet")
    assert list(table["profile.ramp_length"]) == [0.0, 200.0, 400.0]
    assert list(table["status"]) == ["failed", "completed", "completed"]
    assert table.loc[0, "reason"] == "scenario_error"
    assert "ramp_length" in table.loc[0, "error"] and table.loc[1:, "error"].eq("").all()
    assert table.loc[1:, "steps"].eq(199).all()
    for run_dir in table.loc[1:, "run_dir"]:
        assert len(read_trajectories(run_dir)) == 10 * 199

    stamps = {d: (tmp_path / d / "summary.json").stat().st_mtime_ns for d in table.loc[1:, "run_dir"]}
    failed_result = tmp_path / table.loc[0, "run_dir"] / "result.json"
    failed_stamp = failed_result.stat().st_mtime_ns
    assert main(["sweep", sweep, "--out", str(out), "--workers", "2", "--no-progress"]) == 1
    again = pd.read_parquet(out / "sweep.parquet")
    assert list(again["status"]) == ["failed", "completed", "completed"]
    assert {d: (tmp_path / d / "summary.json").stat().st_mtime_ns for d in again.loc[1:, "run_dir"]} == stamps
    assert failed_result.stat().st_mtime_ns != failed_stamp  # the failed case was tried again
    assert json.loads((out / "sweep.json").read_text())["skipped"] == 2


def test_sweep_file_mistakes_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'scenario = "{SHORT}"\nworkers = 3\n[grid]\nplatoon.time_headway = 1.0\n', encoding="utf-8")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any("workers: unknown key" in line for line in err)
    assert any("[grid].platoon.time_headway: must be a non-empty list" in line for line in err)
    assert not (tmp_path / "o").exists()
    missing = tmp_path / "missing.toml"
    missing.write_text('scenario = "nowhere.toml"\n', encoding="utf-8")
    assert main(["sweep", str(missing), "--out", str(tmp_path / "o")]) == 2
    assert "scenario file not found" in capsys.readouterr().err


def test_grid_times_listed_cases_with_stable_names(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(f'scenario = "{SHORT}"\n[grid]\nplatoon.time_headway = [1.0, 1.1]\n'
                    '[[cases]]\nplatoon.perturbations = [{ vehicle = 3, dx = 2.0 }]\n'
                    '[[cases]]\nprofile.ramp_length = 300.0\n', encoding="utf-8")
    cases = load_sweep(path, tmp_path / "out")
    assert len(cases) == 4
    assert cases[0].overrides == {"platoon.time_headway": 1.0, "platoon.perturbations": [{"vehicle": 3, "dx": 2.0}]}
    assert len({c.name for c in cases}) == 4
    assert [c.name for c in load_sweep(path, tmp_path / "elsewhere")] == [c.name for c in cases]

"""Streamed logs: chunks, vehicle selection, and a run folder that survives interruption."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.sumo import run as simulation
from sumo_platoon.sumo.run.hooks import RunHook, default_hooks
from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import TrajectoryWriter, read_trajectories, trajectory_files
from sumo_platoon.scenario import load_scenario


def fake_step(n: int, t: float, offset: int = 0) -> dict:
    index = np.arange(1, n + 1)
    return {"time": np.full(n, t), "vehicle": np.array([f"p.{i}" for i in index], dtype=object), "index": index, "x": 1000.0 - 20 * index, "speed": np.full(n, 20.0),
            "accel": np.zeros(n), "mode": (index % 2).astype(np.int8), "e1": np.zeros(n),
            "e2": np.where(index == 1, np.nan, 0.5), "v_desired": np.full(n, 20.0),
            "headway": np.where(index == 1, np.nan, 1.0), "gap": np.where(index == 1, np.nan, 15.0),
            "edge": np.array(["up"] * n, dtype=object), "lane": np.zeros(n, dtype=np.int64)}


def test_writer_buffers_at_most_a_chunk_and_csv_equals_parquet(tmp_path):
    pytest.importorskip("pyarrow")
    w = TrajectoryWriter(tmp_path, chunk_rows=500, categories={"mode": ["speed", "spacing"]}, csv=True)
    most = 0
    for k in range(101):
        w.append(fake_step(50, 0.1 * k))
        most = max(most, w._rows_buffered)
    w.close()
    assert most < 500 and w.rows_written == 5050
    csv = pd.read_csv(tmp_path / "trajectories.csv")
    pq = pd.read_parquet(tmp_path / "trajectories.parquet")
    assert len(csv) == len(pq) == 5050
    assert list(csv.columns) == list(pq.columns)
    assert csv["vehicle"].iloc[:3].tolist() == ["p.1", "p.2", "p.3"]
    assert set(csv["mode"]) == {"speed", "spacing"}
    assert csv["e2"].isna().sum() == 101  # the leader's missing spacing error is an empty cell
    pd.testing.assert_frame_equal(csv, pq.astype({"mode": str}), check_dtype=False)
    assert not list(tmp_path.glob("*.part"))


def test_log_every_and_selected_vehicles(tmp_path, write_scenario):
    path = write_scenario({"simulation": {"end": 20.0}, "output": {"log_every": 10, "vehicles": [1, 4, 10]}})
    summary = simulation.run_scenario(load_scenario(path), tmp_path / "run", progress=False)
    traj = read_trajectories(tmp_path / "run")
    steps = summary["steps"]
    assert sorted(traj["index"].unique()) == [1, 4, 10]
    assert sorted(traj["vehicle"].unique()) == ["platoon.1", "platoon.10", "platoon.4"]
    assert len(traj) == 3 * len(range(0, steps, 10)) == summary["trajectory_rows"]
    assert np.allclose(np.diff(np.unique(traj["time"])), 1.0)
    # the metrics still see every vehicle at every step
    assert len(pd.read_csv(tmp_path / "run" / "vehicles.csv")) == 10


def test_selected_vehicles_out_of_range_is_a_user_error(write_scenario, capsys):
    path = write_scenario({"output": {"vehicles": [0, 11]}})
    assert main(["run", str(path), "--out", str(path.parent / "o")]) == 2
    err = capsys.readouterr().err
    assert "[output].vehicles: must list vehicle indices 1..10" in err and "Traceback" not in err


def test_sumo_error_mid_run_leaves_a_complete_folder(tmp_path, write_scenario):
    class BadHook(RunHook):
        def after_step(self, p, kernel, state):
            if state.time > 5.0:
                kernel.speeds(["no-such-vehicle"])  # SUMO raises TraCIException

    summary = simulation.run_scenario(load_scenario(write_scenario()), tmp_path / "run", progress=False,
                                      hooks=[*default_hooks(), BadHook()])
    assert summary["status"] == "failed" and summary["reason"] == "sumo_error" and "no-such-vehicle" in summary["cause"]
    assert 5.0 < summary["time_reached"] < 6.0
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert saved["status"] == "failed" and saved["reason"] == "sumo_error"
    traj = pd.read_parquet(tmp_path / "run" / "trajectories.parquet")
    assert len(traj) == saved["trajectory_rows"]


def test_parquet_is_the_default_and_csv_comes_on_request(tmp_path, write_scenario, capsys):
    pytest.importorskip("pyarrow")
    path = write_scenario({"simulation": {"end": 5.0}})
    summary = simulation.run_scenario(load_scenario(path), tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "trajectories.csv").exists()
    traj = pd.read_parquet(tmp_path / "run" / "trajectories.parquet")
    assert len(traj) == summary["trajectory_rows"] == 10 * summary["steps"]
    # the CSV a run writes with --csv is the one `export --csv` makes from the Parquet file afterwards
    assert main(["run", str(path), "--out", str(tmp_path / "both"), "--no-progress", "--csv"]) == 0
    during = (tmp_path / "both" / "trajectories.csv").read_bytes()
    assert main(["export", str(tmp_path / "run"), "--csv"]) == 0
    assert (tmp_path / "run" / "trajectories.csv").read_bytes() == during
    assert main(["export", str(tmp_path / "nowhere"), "--csv"]) == 2
    assert "nowhere: no such folder" in capsys.readouterr().err
    # without Parquet the trajectories are CSV
    csv_only = write_scenario({"simulation": {"end": 5.0}, "output": {"parquet": False}}, name="csv.toml")
    assert main(["run", str(csv_only), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    assert [p.name for p in trajectory_files(tmp_path / "o")] == ["trajectories.csv"]
    assert main(["export", str(tmp_path / "o"), "--csv"]) == 2
    assert "o: has no trajectories.parquet; the run wrote its trajectories as CSV only" in capsys.readouterr().err


@pytest.mark.parametrize("parquet", [True, False])
def test_theorem_figures_are_read_in_chunks(tmp_path, write_scenario, parquet):
    """The after-run deltas are computed chunk by chunk (flat memory) and equal a full read."""
    from sumo_platoon.analysis.theorem import DELTA_COLUMNS, delta_by_vehicle, lemma_1, step_tolerance
    from sumo_platoon.io.trajectories import iter_trajectory_columns

    sc = load_scenario(write_scenario({"output": {"parquet": parquet}}))
    summary = simulation.run_scenario(sc, tmp_path / "run", progress=False)
    traj = read_trajectories(tmp_path / "run")
    traj["delta"] = np.fmax(traj["e1"].abs(), traj["e2"].abs().fillna(0.0))
    full = traj.groupby("vehicle").agg(delta0=("delta", "first"), delta_max=("delta", "max"))
    chunked = delta_by_vehicle(iter_trajectory_columns(tmp_path / "run", DELTA_COLUMNS, chunk_rows=997))
    pd.testing.assert_frame_equal(chunked[["delta0", "delta_max"]].sort_index(), full.sort_index(),
                                  check_names=False, rtol=0, atol=0)
    assert summary["theorem"]["observed"]["max_delta"] == pytest.approx(full["delta_max"].max(), rel=0, abs=0)
    # the run kept the same figures while it logged (DeltaByVehicle), without reading the file back
    dt = summary["step_length"]
    g = summary["theorem"]
    tol = step_tolerance(dt, g["v_sup"], g["lipschitz"])
    assert summary["theorem"]["observed"]["lemma_1"] == lemma_1(chunked, tol) | {"v_d_moved": False}

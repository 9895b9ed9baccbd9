"""sumo-platoon diff: two run folders compared table by table, the pure comparison and real SUMO pairs."""
from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest

from conftest import SHORT
from sumo_platoon.analysis.run_diff import run_difference, summary_difference, table_difference
from sumo_platoon.cli import main as cli
from sumo_platoon.io.trajectories import read_trajectories


def trajectories(n_steps: int = 4, vehicles=("p.1", "p.2", "p.3")) -> pd.DataFrame:
    rows = [{"time": 0.1 * k, "vehicle": v, "index": i + 1, "x": 100.0 - 20 * i + 2.0 * k, "speed": 20.0,
             "mode": "speed" if i else "leader", "gap": np.nan if i == 0 else 15.0}
            for k in range(n_steps) for i, v in enumerate(vehicles)]
    return pd.DataFrame(rows)


# --- the pure comparison -------------------------------------------------------------------------------
def test_identical_tables_have_no_difference():
    d = table_difference("trajectories", trajectories(), trajectories())
    assert d.columns == () and d.labels == () and d.problems == () and d.largest == 0.0
    assert not d.beyond(0.0)


def test_one_perturbed_number_names_its_column_vehicle_and_time():
    a, b = trajectories(), trajectories()
    row = b.index[(b["vehicle"] == "p.2") & np.isclose(b["time"], 0.2)][0]
    b.loc[row, "x"] += 1e-6
    d = table_difference("trajectories", a, b)
    assert [c.column for c in d.columns] == ["x"]
    c = d.columns[0]
    assert c.size == pytest.approx(1e-6) and c.rows == 1
    assert c.where == {"time": pytest.approx(0.2), "vehicle": "p.2"}
    assert c.b - c.a == pytest.approx(1e-6)
    assert [(lab.label, lab.column) for lab in d.labels] == [("p.2", "x")]
    assert d.beyond(0.0) and not d.beyond(1e-5)


def test_text_and_missing_values_differ_without_bound():
    a, b = trajectories(), trajectories()
    b.loc[4, "mode"] = "spacing"
    b.loc[5, "gap"] = np.nan
    d = table_difference("trajectories", a, b)
    assert {c.column: c.size for c in d.columns} == {"mode": math.inf, "gap": math.inf}
    assert d.beyond(1e9)


def test_rows_are_matched_by_time_and_vehicle_not_by_position():
    a = trajectories()
    b = a.sample(frac=1.0, random_state=0)     # the same rows in another order
    assert table_difference("trajectories", a, b).columns == ()
    shorter = table_difference("trajectories", a, a[a["time"] < 0.25])
    assert shorter.problems == ("3 rows only in A",) and shorter.beyond(1.0)


def test_a_column_only_the_second_run_has_is_a_gain_one_only_the_first_has_a_problem():
    a, b = trajectories(), trajectories().assign(estimate="radar")
    gained = table_difference("trajectories", a, b)
    assert gained.gained == ("estimate",) and not gained.beyond(0.0)
    lost = table_difference("trajectories", b, a)
    assert lost.problems == ("columns only in A: estimate",) and lost.beyond(0.0)


def test_summary_leaves_out_timings_paths_and_versions():
    a = {"headway_min": 0.99, "wall_seconds": 3.2, "sumo_command": ["sumo", "/tmp/a"], "package_version": "0.2.0",
         "last_vehicle": {"headway_final": 1.0}, "theorem": {"warnings": ["x"]}}
    b = a | {"wall_seconds": 9.9, "sumo_command": ["sumo", "/tmp/b"], "package_version": "0.3.0"}
    assert summary_difference(a, b).columns == ()
    b = b | {"last_vehicle": {"headway_final": 1.25}, "new_entry": 1}
    d = summary_difference(a, b)
    assert [(c.column, c.size) for c in d.columns] == [("last_vehicle.headway_final", 0.25)]
    assert d.gained == ("new_entry",)
    missing = summary_difference(b, a)
    assert ("new_entry", math.inf) in [(c.column, c.size) for c in missing.columns]


def test_a_table_only_one_run_has_is_a_difference():
    diffs = run_difference({"summary": {}, "vehicles.csv": pd.DataFrame({"vehicle": ["p.1"]})}, {"summary": {}})
    assert [(d.name, d.problems) for d in diffs] == [("vehicles.csv", ("only in A",)), ("summary", ())]


# --- the command ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("diff") / "run"
    assert cli(["run", str(SHORT), "--out", str(out), "--no-progress"]) == 0
    return out


def test_a_copy_of_a_run_is_identical(short_run, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(short_run, copy)
    assert cli(["diff", str(short_run), str(copy)]) == 0
    out = capsys.readouterr().out
    assert "trajectories" in out and "vehicles.csv" in out and "summary" in out
    assert out.strip().endswith("identical")


def _record_digest(run_dir):
    """summary.json's SHA-256 of a trajectory file rewritten on purpose."""
    from sumo_platoon.io.files import file_sha256

    summary = json.loads((run_dir / "summary.json").read_text())
    summary["trajectory_sha256"]["trajectories.parquet"] = file_sha256(run_dir / "trajectories.parquet")
    (run_dir / "summary.json").write_text(json.dumps(summary))


def test_one_perturbed_trajectory_number_exits_1_naming_column_and_vehicle(short_run, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(short_run, copy)
    traj = read_trajectories(copy)
    row = traj.index[(traj["vehicle"] == "platoon.4") & np.isclose(traj["time"], 30.0)][0]
    traj.loc[row, "speed"] += 1e-7
    traj.to_parquet(copy / "trajectories.parquet", index=False)
    _record_digest(copy)   # as a run that wrote this file would: the readers check the file against it
    assert cli(["diff", str(short_run), str(copy)]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("speed "))
    assert "1e-07" in line and "platoon.4" in line and " 30 " in f" {line} "
    assert "differ beyond 0: trajectories" in out
    assert cli(["diff", str(short_run), str(copy), "--tol", "1e-6"]) == 0   # within the tolerance
    assert "within 1e-06" in capsys.readouterr().out


def test_a_changed_figure_of_vehicles_csv_and_the_summary(short_run, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(short_run, copy)
    vehicles = pd.read_csv(copy / "vehicles.csv")
    vehicles.loc[vehicles["vehicle"] == "platoon.7", "min_gap"] += 0.5
    vehicles.to_csv(copy / "vehicles.csv", index=False)
    summary = json.loads((copy / "summary.json").read_text())
    summary["wall_seconds"] += 100.0      # volatile: not a difference
    summary["collisions"] = 3
    (copy / "summary.json").write_text(json.dumps(summary))
    assert cli(["diff", str(short_run), str(copy)]) == 1
    out = capsys.readouterr().out
    assert next(ln for ln in out.splitlines() if ln.strip().startswith("min_gap ")).split()[1] == "0.5"
    assert any(ln.split()[:2] == ["platoon.7", "0.5"] for ln in out.splitlines())
    assert any(ln.split()[:2] == ["collisions", "3"] for ln in out.splitlines())
    assert "wall_seconds" not in out


@pytest.mark.parametrize("case", ["missing", "not_a_run", "one_run"])
def test_bad_folders_are_one_error_line_and_exit_2(short_run, tmp_path, capsys, case):
    (tmp_path / "empty").mkdir()
    a, b = {"missing": (short_run, tmp_path / "nowhere"), "not_a_run": (tmp_path / "empty", tmp_path / "empty"),
            "one_run": (short_run, tmp_path / "empty")}[case]
    assert cli(["diff", str(a), str(b)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    assert {"missing": "no such folder", "not_a_run": "not a run folder",
            "one_run": "not a run folder"}[case] in err


def test_tree_compares_every_run_folder_below_two_roots(short_run, tmp_path, capsys):
    for root in ("a", "b"):
        for name in ("one", "two/deeper"):
            shutil.copytree(short_run, tmp_path / root / name)
    shutil.rmtree(tmp_path / "b" / "two")
    assert cli(["diff", str(tmp_path / "a"), str(tmp_path / "b")]) == 1   # not run folders: compared as trees
    out = capsys.readouterr().out
    assert "run folder: only in A" in out and out.strip().endswith("1 of 2 run folders agree to 0")
    shutil.copytree(short_run, tmp_path / "b" / "two" / "deeper")
    assert cli(["diff", str(tmp_path / "a"), str(tmp_path / "b"), "--tree"]) == 0
    assert capsys.readouterr().out.strip().endswith("2 of 2 run folders agree to 0")


# --- real pairs of SUMO runs ---------------------------------------------------------------------------
@pytest.mark.slow
def test_same_scenario_and_seed_is_identical_other_seed_or_headway_is_not(tmp_path, capsys):
    noisy = ["--set", "sensor.gap_noise=0.1", "--set", "sensor.speed_noise=0.05"]
    runs = {"a": ["--set", "sensor.seed=1"], "b": ["--set", "sensor.seed=1"], "seed": ["--set", "sensor.seed=2"],
            "headway": ["--set", "sensor.seed=1", "--set", "platoon.time_headway=1.2"]}
    for name, extra in runs.items():
        assert cli(["run", str(SHORT), "--out", str(tmp_path / name), "--no-progress", *noisy, *extra]) == 0
    capsys.readouterr()
    assert cli(["diff", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    assert capsys.readouterr().out.strip().endswith("identical")
    for other in ("seed", "headway"):
        assert cli(["diff", str(tmp_path / "a"), str(tmp_path / other)]) == 1
        out = capsys.readouterr().out
        assert "trajectories" in out.split("differ beyond 0:")[1]

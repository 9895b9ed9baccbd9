"""Sweeps that never lie: checked before anything runs, re-run what changed, a table that survives SIGTERM."""
from __future__ import annotations

import json
import shutil
import signal
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.experiments.sweep import load_sweep

from conftest import DATA, dump_toml, scenario_dict
from processes import alive, descendants, one_run, start, start_paused, wait_until


def base_scenario(folder: Path, **platoon) -> Path:
    """A copy of the short scenario and its network files in ``folder`` (so that a test may edit them)."""
    for name in ("short.nod.xml", "short.edg.xml"):
        shutil.copy(DATA / name, folder / name)
    data = scenario_dict()
    data["network"] = {"nodes": "short.nod.xml", "edges": "short.edg.xml"}
    data["platoon"] |= platoon
    path = folder / "base.toml"
    path.write_text(dump_toml(data))
    return path


def sweep_file(folder: Path, body: str, end: float = 5.0) -> Path:
    path = folder / "sweep.toml"
    path.write_text(f'scenario = "base.toml"\n[set]\nsimulation.end = {end}\ndetectors.enabled = false\n{body}\n')
    return path


def test_a_mistake_in_any_case_stops_the_sweep_before_it_runs(tmp_path, capsys):
    base_scenario(tmp_path)
    sweep = sweep_file(tmp_path, "[grid]\nplatoon.time_headway = [1.0, 1.2]\n"
                                 "[[cases]]\nplatoon.vehicles = 4\n[[cases]]\nplatoon.vehicle = 5\n")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {sweep}: [[cases]][1].platoon.vehicle: unknown key (did you mean 'vehicles'?) "
                   "(in 2 of 4 cases)"]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_an_edit_of_the_base_scenario_or_its_files_reruns_the_cases(tmp_path):
    base = base_scenario(tmp_path)
    sweep = sweep_file(tmp_path, "[grid]\nplatoon.time_headway = [1.0, 1.2]\n")
    out = tmp_path / "out"

    def sweep_once():
        assert main(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "2"]) == 0
        return json.loads((out / "sweep.json").read_text()), pd.read_csv(out / "sweep.csv")

    info, table = sweep_once()
    assert info["skipped"] == 0 and (table["vehicles"] == 10).all()
    info, _ = sweep_once()
    assert info["skipped"] == 2   # nothing changed: nothing runs
    base.write_text(base.read_text().replace("vehicles = 10", "vehicles = 8"))
    info, table = sweep_once()
    assert info["skipped"] == 0 and (table["vehicles"] == 8).all()
    edges = tmp_path / "short.edg.xml"
    edges.write_text(edges.read_text().replace('speed="10"', 'speed="12"'))
    info, table = sweep_once()
    assert info["skipped"] == 0
    for run_dir in table["run_dir"]:
        s = one_run(Path(run_dir))
        assert s["profile_v_min"] == 12.0 and s["vehicles"] == 8
        assert {"case.json", "result.json", "record.json"} <= {p.name for p in Path(run_dir).iterdir()}


@pytest.mark.slow
def test_grid_values_of_several_types_still_give_one_table(tmp_path):
    base_scenario(tmp_path)
    sweep = sweep_file(tmp_path, "[grid]\nplatoon.speed = [10, 12.5]\n", end=1.0)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    table = pd.read_parquet(tmp_path / "out" / "sweep.parquet")
    assert sorted(table["platoon.speed"]) == [10.0, 12.5]


@pytest.mark.slow
def test_sigterm_while_the_cases_are_handed_to_the_workers_ends_the_first_case(tmp_path):
    """The signal lands while the sweep hands its second case over (the first is starting): no case runs on."""
    base_scenario(tmp_path)
    sweep = sweep_file(tmp_path, "[grid]\nplatoon.time_headway = [0.9, 1.0, 1.1, 1.2]\n", end=60.0)
    out, mark = tmp_path / "out", tmp_path / "held"
    proc = start_paused(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "1"],
                        "concurrent.futures.thread:ThreadPoolExecutor.submit", mark, at=2, only="_execute_local")
    wait_until(mark.exists, proc, timeout=120, what="the second case handed over")
    kids = descendants(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "Traceback" not in err, err[-2000:]
    table = pd.read_csv(out / "sweep.csv")
    assert list(table["status"]) == ["interrupted"] * 4
    first = Path(table["run_dir"][0], "summary.json")
    if first.exists():   # its process had started: the signal reached it (it did not run to its end)
        assert one_run(first.parent)["status"] == "interrupted"
    assert not any(alive(k) for k in kids)


@pytest.mark.slow
def test_sigterm_ends_the_running_case_and_keeps_the_table(tmp_path):
    base_scenario(tmp_path)
    sweep = sweep_file(tmp_path, "[grid]\nplatoon.time_headway = [0.9, 1.0, 1.1, 1.2]\n", end=60.0)
    out, mark = tmp_path / "out", tmp_path / "held"
    # the second case is held in its loop (its process's command line names it); the first runs through
    second = load_sweep(sweep, out)[1].name
    proc = start_paused(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "1"],
                        "sumo_platoon.sumo.run.loop:Loop.advance", mark, at=100, only=second)

    def one_case_done():
        try:
            return len(pd.read_csv(out / "sweep.csv")) >= 1
        except (OSError, ValueError):
            return False

    wait_until(mark.exists, proc, timeout=120, what="the second case held in its loop")
    wait_until(one_case_done, proc, what="the first case in the table")
    kids = descendants(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "Traceback" not in err
    assert not any(alive(k) for k in kids)
    table = pd.read_csv(out / "sweep.csv").sort_values("index")
    assert len(table) == 4
    assert list(table["status"]) == ["completed"] + ["interrupted"] * 3
    info = json.loads((out / "sweep.json").read_text())
    assert info["interrupted"] == "terminated (SIGTERM)"
    for _, row in table[table["status"] == "interrupted"].iterrows():
        if Path(row["run_dir"], "summary.json").exists():   # the case that was running
            assert one_run(Path(row["run_dir"]))["status"] == "interrupted"
        else:   # not started, or stopped while its process was still starting Python
            assert row["error"].startswith(("not run", "the run's process was killed by SIGTERM before"))
    # running the sweep again finishes it: the completed cases are kept, the others run
    proc = start(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "2"])
    proc.communicate(timeout=300)
    assert proc.returncode == 0
    again = pd.read_csv(out / "sweep.csv")
    assert (again["status"] == "completed").all()
    assert json.loads((out / "sweep.json").read_text())["skipped"] >= 1

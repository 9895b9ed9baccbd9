"""A run folder holds one run, written whole: the transaction, the lock, --force, and two runs at once."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main
from sumo_platoon.io.transaction import FolderLock, FolderTransaction, RunFolderError

from processes import ROOT, one_run, running_phase, staging_of, start, summary_of, wait_until


def tree(folder: Path) -> dict:
    """Every file below a folder with the hash of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# --- the transaction, without SUMO ---------------------------------------------------------------
def test_commit_moves_the_staging_folder_into_place_and_force_replaces_the_old_whole(tmp_path):
    target = tmp_path / "run"
    t = FolderTransaction(target)
    staging = t.begin()
    assert staging.parent == tmp_path and staging.name.startswith(".run.staging-")
    (staging / "summary.json").write_text("{}")
    (staging / "left.part").write_text("half")
    t.commit()
    t.release()
    assert sorted(p.name for p in target.iterdir()) == ["summary.json"]   # part files never get in
    with pytest.raises(RunFolderError, match="holds a run folder already; --force replaces it whole"):
        FolderTransaction(target).begin()
    t = FolderTransaction(target, force=True)
    staging = t.begin()
    (staging / "summary.json").write_text('{"new": 1}')
    t.commit()
    t.release()
    assert sorted(p.name for p in target.iterdir()) == ["summary.json"]
    assert (target / "summary.json").read_text() == '{"new": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]   # no staging, no old folder, no lock


def test_abort_leaves_the_old_folder_as_it_was(tmp_path):
    target = tmp_path / "run"
    target.mkdir()
    (target / "summary.json").write_text("old")
    t = FolderTransaction(target, force=True)
    (t.begin() / "summary.json").write_text("new")
    t.release()   # no commit: a refused scenario
    assert (target / "summary.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_what_a_killed_transaction_left_is_cleaned_or_put_back(tmp_path):
    target = tmp_path / "run"
    (tmp_path / ".run.staging-dead").mkdir()
    moved = tmp_path / ".run.old-dead" / "run"
    moved.mkdir(parents=True)
    (moved / "summary.json").write_text("the run before")
    t = FolderTransaction(target)
    t.begin()
    t.release()
    assert (target / "summary.json").read_text() == "the run before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_text("x"), "exists and is a file"),
    (lambda p: (p.mkdir(), (p / "notes.txt").write_text("mine")), "exists and is not a run folder"),
])
def test_what_is_not_a_run_folder_is_never_replaced(tmp_path, make, message):
    target = tmp_path / "thing"
    make(target)
    before = tree(tmp_path)
    with pytest.raises(RunFolderError, match=message):
        FolderTransaction(target, force=True).begin()
    assert tree(tmp_path) == before


def test_an_empty_folder_is_fine(tmp_path):
    (tmp_path / "run").mkdir()
    t = FolderTransaction(tmp_path / "run")
    (t.begin() / "summary.json").write_text("{}")
    t.commit()
    t.release()
    assert (tmp_path / "run" / "summary.json").exists()


def test_the_lock_keeps_a_second_holder_off_and_goes_with_its_holder(tmp_path):
    first = FolderLock(tmp_path / "run")
    first.acquire()
    with pytest.raises(RunFolderError, match=rf"another run \(pid {os.getpid()}\) is writing this folder"):
        FolderLock(tmp_path / "run").acquire()
    first.release()
    assert not (tmp_path / ".run.lock").exists()
    # a holder that dies lets go (the kernel drops a flock with its process)
    code = "from sumo_platoon.io.transaction import FolderLock as L; import os; L(__import__('pathlib').Path(%r)).acquire(); os._exit(0)"
    subprocess.run([sys.executable, "-c", code % str(tmp_path / "run")], check=True,
                   env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert (tmp_path / ".run.lock").exists()   # left behind by the dead holder ...
    again = FolderLock(tmp_path / "run")
    again.acquire()                             # ... and no obstacle
    again.release()


# --- runs into existing folders ----------------------------------------------------------------
def test_a_rerun_with_force_replaces_every_file_of_the_old_run(write_scenario, tmp_path, capsys):
    out = tmp_path / "run"
    big = write_scenario({"simulation": {"end": 5.0}}, name="big.toml")
    small = write_scenario({"simulation": {"end": 5.0}, "platoon": {"vehicles": 4},
                            "detectors": {"enabled": False}, "output": {"parquet": False}}, name="small.toml")
    assert main(["run", str(big), "--out", str(out), "--no-progress"]) == 0
    assert {"trajectories.parquet", "detectors.csv", "validation.csv", "e1.xml"} <= set(tree(out))
    before = tree(out)
    capsys.readouterr()
    assert main(["run", str(small), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a run folder already; --force replaces it whole" in err[0] and str(out) in err[0]
    assert tree(out) == before                  # refused: not one byte changed
    assert main(["run", str(small), "--out", str(out), "--no-progress", "--force"]) == 0
    files = set(tree(out))
    assert not files & {"trajectories.parquet", "detectors.csv", "validation.csv", "e1.xml", "detectors.json"}
    assert pd.read_csv(out / "trajectories.csv")["vehicle"].nunique() == 4
    assert one_run(out)["vehicles"] == 4
    # the recorded command names the folder the run ends in, not its staging folder
    cmd = (out / "sumo_command.txt").read_text()
    assert f"--net-file {out}/network.net.xml" in cmd and "staging" not in cmd
    assert "staging" not in (out / "summary.json").read_text()


def test_a_refused_scenario_leaves_the_old_folder_untouched(write_scenario, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"status": "completed"}')
    (out / "network.net.xml").write_text("<net/>")
    before = tree(out)
    refused = write_scenario({"profile": {"ramp_length": 5.0}}, name="steep.toml")   # found only by prepare
    assert main(["run", str(refused), "--out", str(out), "--no-progress", "--force"]) == 2
    assert "ramp_length" in capsys.readouterr().err
    assert tree(out) == before   # netconvert ran for the new run, in its staging folder: that is gone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "steep.toml"]


# --- two runs at once ----------------------------------------------------------------------------
@pytest.mark.slow
def test_a_second_run_into_a_folder_being_written_gets_one_line_and_exit_2(tmp_path):
    out = tmp_path / "run"
    first = start(["run", str(ROOT / "scenarios" / "workzone.toml"), "--out", str(out), "--no-progress"])
    wait_until(lambda: running_phase(out) == "loop", first, what="the first run's loop")
    second = subprocess.run([sys.executable, "-m", "sumo_platoon", "run", str(ROOT / "tests" / "data" / "short.toml"),
                             "--out", str(out), "--no-progress", "--force"], cwd=ROOT, capture_output=True, text=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert second.returncode == 2
    lines = second.stderr.strip().splitlines()
    assert lines == [f"error: {out}: another run (pid {first.pid}) is writing this folder; wait for it to end "
                     "or choose another --out"]
    assert staging_of(out) is not None   # the first run goes on, alone
    first.communicate(timeout=120)
    assert first.returncode == 0
    s = one_run(out)
    assert s["status"] == "completed" and s["vehicles"] == 100
    traj = pd.read_parquet(out / "trajectories.parquet")
    assert traj["vehicle"].nunique() == 100 and len(traj) == s["trajectory_rows"]
    assert summary_of(out)["steps"] == 4499


@pytest.mark.slow
def test_sigterm_during_a_comparison_keeps_its_table_and_ends_the_model_process(tmp_path):
    import signal

    from processes import alive, descendants, start_paused

    out, mark = tmp_path / "cmp", tmp_path / "held"
    # the second model's process is held as its run starts (its folder, .../krauss, is an argument)
    proc = start_paused(["compare", str(ROOT / "tests" / "data" / "short.toml"), "--out", str(out), "--no-progress",
                         "--models", "paper", "krauss", "idm", "--end", "60"],
                        "sumo_platoon.sumo.run.supervision:run_scenario", mark, only=f"{os.sep}krauss'")
    wait_until(mark.exists, proc, timeout=120, what="the second model's run")
    assert (staging_of(out) / "paper" / "summary.json").exists()
    kids = descendants(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "Traceback" not in err
    assert not any(alive(k) for k in kids)
    table = pd.read_csv(out / "comparison.csv")
    assert list(table["model"]) == ["paper", "krauss", "idm"]
    assert table["status"].iloc[0] == "completed" and set(table["status"].iloc[1:]) == {"interrupted"}
    assert one_run(out / "paper")["status"] == "completed"
    assert staging_of(out) is None and not (tmp_path / ".cmp.lock").exists()

"""A full disk and a file-size limit during a real SUMO run: status failed with the cause, no part files, no traceback.

The full disk is a small tmpfs (needs root to mount); the file-size limit is
RLIMIT_FSIZE set in the run's process before it starts (works anywhere).
"""
from __future__ import annotations

import resource
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from processes import ROOT, one_run, start

pytestmark = pytest.mark.slow
WORKZONE = ROOT / "scenarios" / "workzone.toml"


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a tmpfs of a given size (``small_disk("8m")``); skipped where it cannot be mounted."""
    mounted = []

    def make(size: str) -> Path:
        where = tmp_path / f"disk{len(mounted)}"
        where.mkdir()
        if shutil.which("mount") is None:
            pytest.skip("no mount command: the full-disk test needs a small tmpfs")
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or 'not root'}): "
                        "the file-size-limit test covers the same path")
        mounted.append(where)
        return where

    yield make
    for where in mounted:
        subprocess.run(["umount", str(where)], check=False)


def run_to_end(args, **kwargs):
    proc = start(args, **kwargs)
    out, err = proc.communicate(timeout=300)
    assert "Traceback" not in err, err
    return proc.returncode, out, err


def test_a_full_disk_in_the_loop_fails_the_run_and_keeps_no_half_file(small_disk):
    out = small_disk("8m") / "run"
    code, stdout, _ = run_to_end(["run", str(WORKZONE), "--out", str(out), "--no-progress"])
    assert code == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("failed", "output_error", "loop")
    assert "cannot write trajectories.parquet: No space left on device (at t = " in s["cause"]
    assert s["cause"] in stdout
    assert not list(out.glob("trajectories.*")) and s["trajectory_rows"] == 0
    assert len(pd.read_csv(out / "vehicles.csv")) == 100   # the figures of the run so far are kept
    assert 0 < s["time_end"] < 450


def test_sumo_outputs_cut_short_by_a_full_disk_are_not_kept(small_disk):
    out = small_disk("1m") / "run"
    code, _, _ = run_to_end(["run", str(WORKZONE), "--out", str(out), "--no-progress", "--set",
                             "output.log_every=1000"])
    assert code == 1
    s = one_run(out)
    assert (s["status"], s["reason"]) == ("failed", "output_error")
    assert "ended before its last line (a full disk or a file-size limit) and is not kept" in s["cause"]
    for name in ("e1_instant.xml", "e2.xml"):   # the large ones, written last
        assert name in s["cause"] and not (out / name).exists()
    for path in out.glob("*.xml"):   # what is kept ends as XML must
        assert path.read_bytes().rstrip().endswith(b">")


def _limit_file_size(limit: int):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_a_file_size_limit_fails_the_run_with_efbig(tmp_path):
    out = tmp_path / "run"
    code, _, _ = run_to_end(["run", str(WORKZONE), "--out", str(out), "--no-progress"],
                            preexec_fn=_limit_file_size(4 << 20))
    assert code == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("failed", "output_error", "loop")
    assert "cannot write trajectories.parquet: File too large" in s["cause"]
    assert not list(out.glob("trajectories.*"))
    assert all(p.stat().st_size <= 4 << 20 for p in out.iterdir())

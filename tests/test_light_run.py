"""What keeps a default run light: no pandas in it, tables written as pandas writes them, lanes from the route."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.analysis.table import Table
from sumo_platoon.io.files import read_csv_columns, write_csv
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).parent / "data"


def test_tables_are_written_and_read_as_pandas_does(tmp_path):
    table = Table.from_rows([{"detector": "e1_a", "x": 0.1, "n": 3, "ok": True, "note": 'a, "quoted" one'},
                             {"detector": "e2_b", "x": float("nan"), "n": None, "ok": False, "note": None},
                             {"detector": "e1_c", "x": 1e-5, "n": 7, "ok": True, "note": "plain"}],
                            ["detector", "x", "n", "ok", "note"])
    assert table["n"].dtype == float and table["ok"].dtype == bool   # a missing whole number makes floats
    write_csv(tmp_path / "ours.csv", table)
    pd.DataFrame({c: table[c] for c in table.names}).to_csv(tmp_path / "pandas.csv", index=False)
    assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()
    back = read_csv_columns(tmp_path / "ours.csv")
    assert back["ok"].tolist() == [True, False, True] and np.isnan(back["x"][1]) and back["note"][0] == 'a, "quoted" one'
    frame = pd.read_csv(tmp_path / "ours.csv")
    assert all(back[c].dtype.kind == frame[c].dtype.kind or frame[c].dtype == object for c in frame.columns)


def test_a_default_run_imports_neither_pandas_nor_matplotlib(tmp_path):
    code = ("import sys, contextlib, io\n"
            "from sumo_platoon.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    main(['run', {str(DATA / 'short.toml')!r}, '--out', {str(tmp_path / 'run')!r}, '--no-progress'])\n"
            "print(sorted(m for m in ('pandas', 'matplotlib', 'numpy.ma', 'numpy.random') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stderr[-2000:]
    assert (tmp_path / "run" / "trajectories.parquet").is_file() and (tmp_path / "run" / "validation.csv").is_file()


def test_lanes_from_the_route_are_the_lanes_sumo_reports(tmp_path, monkeypatch):
    """Across a bend, a branch and a lane drop: the log's edge and lane columns as if SUMO were asked for every row."""
    from sumo_platoon.cli import main
    from sumo_platoon.sumo import lanes

    args = ["run", str(DATA / "junction.toml"), "--no-progress"]
    assert main(args + ["--out", str(tmp_path / "route")]) == 0
    monkeypatch.setattr(lanes.LaneTracker, "codes", lambda self, numbers, ids, x: self.kernel.read_lanes(ids))
    assert main(args + ["--out", str(tmp_path / "sumo")]) == 0
    a, b = read_trajectories(tmp_path / "route"), read_trajectories(tmp_path / "sumo")
    assert a["edge"].nunique() > 4   # junction lanes among them
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.slow
def test_sigterm_during_a_big_set_up_ends_the_run_within_a_second(tmp_path):
    """While the run is prepared (Python) and while SUMO inserts 8000 vehicles on one lane (one long call)."""
    n = 8000
    (tmp_path / "r.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{20 * n + 1000}" y="0"/>'
                                        '</nodes>')
    (tmp_path / "r.edg.xml").write_text('<edges><edge id="up" from="a" to="b" numLanes="1" speed="20"/></edges>')
    scenario = tmp_path / "big.toml"
    scenario.write_text(f'[simulation]\nend = 1.0\n[network]\nnodes = "r.nod.xml"\nedges = "r.edg.xml"\n'
                        f'[route]\nedges = ["up"]\n[platoon]\nvehicles = {n}\ntime_headway = 1.0\n'
                        f'leader_position = {20 * n + 100}\n[detectors]\nenabled = false\n')
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for phase in ("preparing", "sumo"):
        out = tmp_path / phase
        proc = subprocess.Popen([sys.executable, "-m", "sumo_platoon", "run", str(scenario), "--out", str(out),
                                 "--no-progress"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        marker = (out / "platoon.rou.xml") if phase == "preparing" else (out / "sumo.log")
        while not marker.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.01)
        if phase == "sumo":
            time.sleep(0.3)   # SUMO has loaded the routes and is inserting
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=30)
        assert time.monotonic() - t0 < 1.0, phase
        assert code in (1, -signal.SIGTERM), (phase, code)

"""What keeps a default run light: no pandas in it, tables written as pandas writes them, lanes from the route."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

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
    from sumo_platoon.sumo.step import lanes

    args = ["run", str(DATA / "junction.toml"), "--no-progress"]
    assert main(args + ["--out", str(tmp_path / "route")]) == 0
    monkeypatch.setattr(lanes.LaneTracker, "codes", lambda self, numbers, ids, x: self.kernel.read_lanes(ids))
    assert main(args + ["--out", str(tmp_path / "sumo")]) == 0
    a, b = read_trajectories(tmp_path / "route"), read_trajectories(tmp_path / "sumo")
    assert a["edge"].nunique() > 4   # junction lanes among them
    pd.testing.assert_frame_equal(a, b)

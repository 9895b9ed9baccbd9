"""Run-folder outputs: streamed trajectories, atomic JSON/CSV writes.

Files are written under a temporary name and renamed when complete, so a
file under its final name is never half written.  Trajectories are streamed
in chunks; on an interrupted run what was logged so far is still closed and
renamed, and ``summary.json`` says how far the run got.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pandas as pd

#: Columns of ``trajectories.csv`` / ``.parquet``, in order, with units.
TRAJECTORY_COLUMNS = {
    "time": "s",
    "vehicle": "SUMO vehicle id",
    "index": "1 = leader",
    "x": "route position of the front bumper, m",
    "speed": "m/s, as SUMO reports it",
    "accel": "commanded acceleration, m/s^2",
    "mode": '"speed" or "spacing" (active branch)',
    "e1": "speed error v - v_d(x), m/s",
    "e2": "spacing error (x_ahead - x) - T*v, m; empty for the leader",
    "v_desired": "v_d(x), m/s",
    "headway": "(x_ahead - x) / v, s; empty for the leader",
    "gap": "bumper-to-bumper gap to the vehicle ahead, m; empty for the leader",
    "edge": "SUMO edge id",
    "lane": "SUMO lane index",
}


def _clean(obj):
    """JSON-safe copy: NaN/inf become null, numpy scalars become Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: Path, data: dict) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(_clean(data), indent=2, sort_keys=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def write_csv(path: Path, df: pd.DataFrame) -> None:
    """Write a DataFrame as CSV atomically."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    df.to_csv(tmp, index=False)
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


@contextlib.contextmanager
def signals_deferred():
    """Hold SIGINT/SIGTERM back while a chunk is written, so a file never ends mid-chunk.

    Python's handlers run in the main thread whichever thread the signal hits
    (Arrow's writer calls back into Python), so they are swapped for one that
    only notes the signal; it is raised again, to the old handler, when the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    old = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if caught:
            signal.raise_signal(caught[0])


def parquet_available() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


class TrajectoryWriter:
    """Stream trajectory rows to CSV (and Parquet) in chunks.

    ``append`` takes one step's columns as arrays; rows are buffered and
    flushed every ``chunk_rows`` rows, so memory stays flat on long runs.
    ``close`` flushes and renames the files to their final names.

    ``categories`` maps a column to its labels: that column is then appended
    as integer codes (cheap per step) and written as the labels (a
    dictionary column in Parquet).  With pyarrow installed both files are
    written by Arrow (several times faster than pandas' CSV writer); without
    it, pandas writes the CSV.  ``csv=False`` writes Parquet alone (when
    pyarrow is there): formatting floats as text is most of a chunk's cost.
    """

    def __init__(self, out_dir: Path, parquet: bool = True, chunk_rows: int = 200_000,
                 name: str = "trajectories", categories: dict | None = None, csv: bool = True):
        self.out_dir = Path(out_dir)
        self.csv_path = self.out_dir / f"{name}.csv"
        self.parquet_path = self.out_dir / f"{name}.parquet"
        self._csv_tmp = self.csv_path.with_name(self.csv_path.name + ".part")
        self._pq_tmp = self.parquet_path.with_name(self.parquet_path.name + ".part")
        self.arrow = parquet_available()
        self.parquet = parquet and self.arrow
        self.csv = csv or not self.parquet
        self.chunk_rows = chunk_rows
        self.categories = {c: [str(x) for x in labels] for c, labels in (categories or {}).items()}
        self._buf: list[dict] = []
        self._rows_buffered = 0
        self.rows_written = 0
        self._csv = open(self._csv_tmp, "wb") if self.csv else None
        if self._csv:
            self._csv.write((",".join(TRAJECTORY_COLUMNS) + "\n").encode())
        self._csv_writer = None
        self._pq_writer = None
        self._schema = None

    def append(self, columns: dict) -> None:
        n = len(columns["time"])
        if n == 0:
            return
        self._buf.append(columns)
        self._rows_buffered += n
        if self._rows_buffered >= self.chunk_rows:
            self.flush()

    def _column(self, name: str) -> np.ndarray:
        return np.concatenate([np.asarray(b[name]) for b in self._buf])

    def flush(self) -> None:
        if not self._buf:
            return
        with signals_deferred():
            self._flush()

    def _flush(self) -> None:
        cols = {c: self._column(c) for c in TRAJECTORY_COLUMNS}
        labels = self.categories
        self._buf.clear()
        self._rows_buffered = 0
        n = len(cols["time"])
        if self.arrow:
            self._write_arrow(cols, labels)
        else:
            self._write_pandas(cols, labels)
        self.rows_written += n

    def _write_arrow(self, cols: dict, labels: dict) -> None:
        import pyarrow as pa
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        arrays = {}
        for c, a in cols.items():
            if c in labels:
                arrays[c] = pa.DictionaryArray.from_arrays(pa.array(a.astype(np.int32)), pa.array(labels[c]))
            else:
                arrays[c] = pa.array(a, from_pandas=True)  # NaN -> null: an empty CSV cell
        table = pa.table(arrays)
        if self._schema is None:
            self._schema = table.schema
        else:
            table = table.cast(self._schema)
        if self._csv is not None:
            if self._csv_writer is None:
                self._csv_writer = pacsv.CSVWriter(self._csv, table.schema,
                                                   write_options=pacsv.WriteOptions(include_header=False))
            self._csv_writer.write_table(table)
        if self.parquet:
            if self._pq_writer is None:
                # dictionary pages only where values repeat (ids, labels, edges): trying them on
                # the float columns is most of Parquet's default cost (measured 2.4x slower)
                self._pq_writer = pq.ParquetWriter(self._pq_tmp, table.schema,
                                                   use_dictionary=[c for c in ("vehicle", "mode", "edge")
                                                                   if c in table.column_names])
            self._pq_writer.write_table(table)

    def _write_pandas(self, cols: dict, labels: dict) -> None:
        cols = dict(cols)
        for c, codes in list(cols.items()):
            if c in labels:
                cols[c] = np.asarray(labels[c], dtype=object)[codes]
        pd.DataFrame(cols).to_csv(self._csv, index=False, header=False)

    def close(self) -> None:
        """Flush what is buffered and give the files their final names."""
        try:
            self.flush()
        finally:
            if self._csv_writer is not None:
                self._csv_writer.close()
            if self._csv is not None:
                self._csv.close()
                os.replace(self._csv_tmp, self.csv_path)
            if self._pq_writer is not None:
                self._pq_writer.close()
                os.replace(self._pq_tmp, self.parquet_path)

"""Trajectories: the columns of ``trajectories.csv`` / ``.parquet``, streamed writing, one reader.

Trajectories are streamed in chunks; on an interrupted run what was logged so
far is still closed and renamed.  :func:`read_trajectories` is the one way
the package reads them back (Parquet when it is there, else CSV).
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from .files import OutputError, discard, fsync_file, parquet_available, part_path, signals_deferred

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

#: Columns written only when a scenario asks for them: name -> (unit / meaning, when).
OPTIONAL_COLUMNS = {
    "estimate": ('what the law\'s view of the vehicle ahead rests on: "radar" (the filter) or "v2v" (received '
                 'commands), "none" for the leader', "[sensor] compensation = \"predictor\""),
}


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
                 name: str = "trajectories", categories: dict | None = None, csv: bool = True, extra=()):
        self.out_dir = Path(out_dir)
        self.csv_path = self.out_dir / f"{name}.csv"
        self.parquet_path = self.out_dir / f"{name}.parquet"
        self._csv_tmp = part_path(self.csv_path)
        self._pq_tmp = part_path(self.parquet_path)
        self.arrow = parquet_available()
        self.parquet = parquet and self.arrow
        self.csv = csv or not self.parquet
        self.chunk_rows = chunk_rows
        self.categories = {c: [str(x) for x in labels] for c, labels in (categories or {}).items()}
        self.columns = [*TRAJECTORY_COLUMNS, *extra]   # the schema's, then the optional ones asked for
        self._buf: list[dict] = []
        self._rows_buffered = 0
        self.rows_written = 0
        with _writing(self.csv_path.name):
            self._csv = open(self._csv_tmp, "wb") if self.csv else None
            if self._csv:
                self._csv.write((",".join(self.columns) + "\n").encode())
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
        """Write the buffered rows as one chunk; a failed write drops both files (:meth:`abort`)."""
        if not self._buf:
            return
        with signals_deferred():
            try:
                self._flush()
            except BaseException:
                self.abort()   # a file that lost a chunk must never get its name
                raise

    def _flush(self) -> None:
        cols = {c: self._column(c) for c in self.columns}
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
            with _writing(self.csv_path.name):
                if self._csv_writer is None:
                    self._csv_writer = pacsv.CSVWriter(self._csv, table.schema,
                                                       write_options=pacsv.WriteOptions(include_header=False))
                self._csv_writer.write_table(table)
        if self.parquet:
            with _writing(self.parquet_path.name):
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
        import pandas as pd

        with _writing(self.csv_path.name):
            pd.DataFrame(cols).to_csv(self._csv, index=False, header=False)

    def flush_buffers(self) -> None:
        """Hand what the open CSV file holds in memory to the system (before a fork: it must not be written twice)."""
        if self._csv is not None:
            with _writing(self.csv_path.name):
                self._csv.flush()

    def close(self) -> None:
        """Flush what is buffered, flush the files to disk and give them their final names.

        If any of it fails, the part files are removed (:meth:`abort`) and
        :class:`~sumo_platoon.io.files.OutputError` names the file.
        """
        try:
            self.flush()
            done = []
            if self._csv_writer is not None:
                with _writing(self.csv_path.name):
                    self._csv_writer.close()
            if self._csv is not None:
                with _writing(self.csv_path.name):
                    self._csv.close()
                done.append((self._csv_tmp, self.csv_path))
            if self._pq_writer is not None:
                with _writing(self.parquet_path.name):
                    self._pq_writer.close()
                done.append((self._pq_tmp, self.parquet_path))
            for tmp, path in done:   # every file on disk before any gets its name
                with _writing(path.name):
                    fsync_file(tmp)
            for tmp, path in done:
                os.replace(tmp, path)
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Close the files without keeping them: a failed write leaves no part file and no trajectory file."""
        for handle in (self._csv_writer, self._csv, self._pq_writer):
            if handle is not None:
                try:
                    handle.close()
                except Exception:
                    pass
        self._csv_writer = self._csv = self._pq_writer = None
        self._buf.clear()
        self._rows_buffered = 0
        self.rows_written = 0
        for tmp in (self._csv_tmp, self._pq_tmp):
            discard(tmp)


@contextlib.contextmanager
def _writing(name: str):
    """Turn an I/O error while writing ``name`` into an OutputError that names it."""
    try:
        yield
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(name, exc) from None


def trajectory_files(run_dir: Path) -> list[Path]:
    """The trajectory files of a run folder, the one to read first (Parquet) first."""
    run_dir = Path(run_dir)
    return [p for p in (run_dir / "trajectories.parquet", run_dir / "trajectories.csv") if p.is_file()]


def read_trajectories(run_dir: Path, columns=None):
    """A run folder's trajectories as a DataFrame (``columns``: only those).

    Reads ``trajectories.parquet`` when it exists and pyarrow is installed,
    else ``trajectories.csv``; FileNotFoundError when the folder has neither.
    """
    import pandas as pd

    files = trajectory_files(run_dir)
    if not files:
        raise FileNotFoundError(f"{run_dir}: no trajectories.parquet or trajectories.csv")
    if files[0].suffix == ".parquet" and parquet_available():
        return pd.read_parquet(files[0], columns=list(columns) if columns is not None else None)
    csv = Path(run_dir) / "trajectories.csv"
    if not csv.is_file():
        raise FileNotFoundError(f"{run_dir}: trajectories.parquet needs pyarrow, and there is no trajectories.csv")
    return pd.read_csv(csv, usecols=list(columns) if columns is not None else None)


def iter_trajectory_columns(run_dir: Path, columns, chunk_rows: int = 200_000):
    """The given columns of a run folder's trajectories as numpy arrays, in chunks (memory stays flat).

    Yields one dict ``{column: array}`` per chunk; nothing when the folder has no trajectories.
    """
    files = trajectory_files(run_dir)
    if not files:
        return
    if files[0].suffix == ".parquet" and parquet_available():
        import pyarrow.parquet as papq

        for batch in papq.ParquetFile(files[0]).iter_batches(batch_size=chunk_rows, columns=list(columns)):
            yield {c: batch.column(c).to_numpy(zero_copy_only=False) for c in columns}
        return
    csv = Path(run_dir) / "trajectories.csv"
    if csv.is_file():
        import pandas as pd

        for chunk in pd.read_csv(csv, usecols=list(columns), chunksize=chunk_rows):
            yield {c: chunk[c].to_numpy() for c in columns}

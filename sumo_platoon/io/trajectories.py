"""Trajectories: the columns of ``trajectories.parquet`` / ``.csv``, streamed writing, one reader.

Trajectories are streamed in chunks; on an interrupted run what was logged so
far is still closed and renamed.  :func:`read_trajectories` is the one way
the package reads them back (Parquet when it is there, else CSV).

Every trajectory file is checked when it is read: its SHA-256 against the one
``summary.json`` records (``trajectory_sha256``), and each Parquet page against
its CRC (the writer stores page checksums).  A file that fails either is a
:class:`~sumo_platoon.io.run_folder.FolderProblem`, never wrong numbers.

Parquet is the run folder's trajectory format; CSV is written on request
(``[output] csv = true``, ``sumo-platoon run --csv``) or afterwards from the
Parquet file (``sumo-platoon export RUN --csv``, :func:`export_csv`).  The
writer builds its Arrow arrays straight from numpy buffers: pyarrow's own
conversions of numpy arrays and lists import pandas, which a default run
does without (docs/design-decisions.md).
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from .files import OutputError, discard, file_sha256, fsync_file, parquet_available, parquet_installed, part_path, \
    signals_deferred, write_with
from .run_folder import SUMMARY, FolderProblem

#: Columns of ``trajectories.parquet`` / ``.csv``, in order, with units.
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
    "platoon": ("the platoon an automated vehicle is in (an integer id; -1 for a scenario platoon's member); its "
                "index is its place in it", "[automation]"),
}

#: The integer columns (codes included) of an empty log; the others are floats.
_EMPTY_DTYPES = {"index": np.int64, "lane": np.int64, "vehicle": np.int64, "edge": np.int64, "mode": np.int8,
                 "estimate": np.int8, "platoon": np.int64}

#: Rows buffered before a chunk is written (one Parquet row group): about 2 MB of arrays; larger
#: groups cost peak memory and save little time.
CHUNK_ROWS = 20_000
#: Text columns whose values repeat (Parquet dictionary pages); the float columns are stored
#: byte-stream-split instead, which compresses them better at the same speed.
DICTIONARY_COLUMNS = ("vehicle", "mode", "edge")


class TrajectoryWriter:
    """Stream trajectory rows to Parquet (and CSV) in chunks.

    ``append`` takes one step's columns as arrays; rows are buffered and
    flushed every ``chunk_rows`` rows, so memory stays flat on long runs.
    ``close`` flushes and renames the files to their final names.

    ``categories`` maps a column to its labels: that column is then appended
    as integer codes and written as a dictionary column (its labels in
    Parquet, as text in CSV).  ``labels`` does the same for columns written
    as plain text (vehicle and edge ids); its label lists may grow during the
    run.  ``extra`` names columns of :data:`OPTIONAL_COLUMNS` to write too.
    ``on_chunk(columns)`` sees each chunk's columns (codes as appended) before
    they are written.  Without pyarrow, pandas writes the CSV alone.
    """

    def __init__(self, out_dir: Path, parquet: bool = True, chunk_rows: int = CHUNK_ROWS,
                 name: str = "trajectories", categories: dict | None = None, csv: bool = False,
                 labels: dict | None = None, extra=(), on_chunk=None):
        self.out_dir = Path(out_dir)
        self.csv_path = self.out_dir / f"{name}.csv"
        self.parquet_path = self.out_dir / f"{name}.parquet"
        self._csv_tmp = part_path(self.csv_path)
        self._pq_tmp = part_path(self.parquet_path)
        self.arrow = parquet_installed()   # imported at the first chunk, not before the run starts
        self.parquet = parquet and self.arrow
        self.csv = csv or not self.parquet
        self.chunk_rows = chunk_rows
        self.categories = {c: [str(x) for x in values] for c, values in (categories or {}).items()}
        self.labels = dict(labels or {})
        self.columns = [*TRAJECTORY_COLUMNS, *extra]   # the schema's, then the optional ones asked for
        self.on_chunk = on_chunk
        self._buf: list[dict] = []
        self._rows_buffered = 0
        self.rows_written = 0
        self.digests: dict[str, str] = {}   # SHA-256 of each file closed, by name (summary.json's trajectory_sha256)
        with _writing(self.csv_path.name):
            self._csv = open(self._csv_tmp, "wb") if self.csv else None
            if self._csv:
                self._csv.write((",".join(self.columns) + "\n").encode())
        self._csv_writer = None
        self._pq_writer = None
        self._schema = None
        self.aborted = False

    def append(self, columns: dict) -> None:
        n = len(columns["time"])
        if n == 0:
            return
        self._buf.append(columns)
        self._rows_buffered += n
        if self._rows_buffered >= self.chunk_rows:
            self.flush()

    def _column(self, name: str) -> np.ndarray:
        if len(self._buf) == 1:   # one chunk appended (a run's log assembles its chunks whole): no copy
            return np.asarray(self._buf[0][name])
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
        self._buf.clear()
        self._rows_buffered = 0
        n = len(cols["time"])
        if self.on_chunk is not None:
            self.on_chunk(cols)
        if self.arrow:
            self._write_arrow(cols)
        else:
            self._write_pandas(cols)
        self.rows_written += n

    def _arrow_table(self, cols: dict):
        import pyarrow as pa

        arrays = {}
        for c, a in cols.items():
            if c in self.categories:
                arrays[c] = pa.DictionaryArray.from_arrays(_arrow_numbers(a.astype(np.int32)),
                                                           _arrow_strings(self.categories[c]))
            elif c in self.labels:
                arrays[c] = _arrow_labels(a, self.labels[c])
            elif a.dtype == object:
                arrays[c] = _arrow_strings(a)
            else:
                arrays[c] = _arrow_numbers(a)
        return pa.table(arrays)

    def _write_arrow(self, cols: dict) -> None:
        table = self._arrow_table(cols)
        if self._schema is None:
            self._schema = table.schema
        elif table.schema != self._schema:
            table = table.cast(self._schema)
        if self._csv is not None:
            import pyarrow.csv as pacsv

            with _writing(self.csv_path.name):
                if self._csv_writer is None:
                    self._csv_writer = pacsv.CSVWriter(self._csv, table.schema,
                                                       write_options=pacsv.WriteOptions(include_header=False))
                self._csv_writer.write_table(table)
        if self.parquet:
            with _writing(self.parquet_path.name):
                if self._pq_writer is None:
                    import pyarrow.parquet as pq

                    names = table.column_names
                    floats = [c for c in names if table.schema.field(c).type == "double"]
                    self._pq_writer = pq.ParquetWriter(self._pq_tmp, table.schema,
                                                       use_dictionary=[c for c in DICTIONARY_COLUMNS if c in names],
                                                       use_byte_stream_split=floats, write_page_checksum=True)
                self._pq_writer.write_table(table)

    def _write_pandas(self, cols: dict) -> None:
        cols = dict(cols)
        for c, values in {**self.categories, **self.labels}.items():
            if c in cols:
                cols[c] = np.asarray(list(values), dtype=object)[cols[c]]
        import pandas as pd

        with _writing(self.csv_path.name):
            pd.DataFrame(cols).to_csv(self._csv, index=False, header=False)

    def flush_buffers(self) -> None:
        """Hand what the open CSV file holds in memory to the system (before a fork: it must not be written twice)."""
        if self._csv is not None:
            with _writing(self.csv_path.name):
                self._csv.flush()

    def close(self) -> None:
        """Flush what is buffered, flush the files to disk and give them their final names (a Parquet file
        with no rows when nothing was logged, so that every run folder holds its trajectories' schema).

        If any of it fails, the part files are removed (:meth:`abort`) and
        :class:`~sumo_platoon.io.files.OutputError` names the file.
        """
        if self.aborted:   # a failed write dropped the files: nothing is to get a name
            return
        try:
            self.flush()
            if self.parquet and self._pq_writer is None:
                self._write_arrow({c: np.empty(0, dtype=_EMPTY_DTYPES.get(c, float)) for c in self.columns})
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
                    self.digests[path.name] = file_sha256(tmp)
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
        self.aborted = True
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


# --- Arrow arrays from numpy buffers and back (no pandas) -------------------------------------
def _arrow_numbers(a: np.ndarray):
    """An Arrow array sharing a numeric array's buffer; NaN becomes null (an empty CSV cell)."""
    import pyarrow as pa

    a = np.ascontiguousarray(a)
    validity = None
    if a.dtype.kind == "f":
        missing = np.isnan(a)
        if missing.any():
            validity = pa.py_buffer(np.packbits(~missing, bitorder="little"))
    return pa.Array.from_buffers(pa.from_numpy_dtype(a.dtype), len(a), [validity, pa.py_buffer(a)])


def _arrow_strings(values):
    """An Arrow string array of ``values`` (a sequence of str)."""
    import pyarrow as pa

    data = [str(v).encode() for v in values]
    offsets = np.zeros(len(data) + 1, dtype=np.int32)
    np.cumsum([len(b) for b in data], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(data), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))])


def _arrow_labels(codes: np.ndarray, labels):
    """An Arrow string array of ``labels[codes]``, gathered in numpy.

    Arrow's own ``dictionary_decode`` would do the same, but its first call
    loads pyarrow's compute kernels, several MiB of memory for a few lines of work.
    """
    import pyarrow as pa

    words = [str(v).encode() for v in labels]
    sizes = np.array([len(w) for w in words], dtype=np.int64)
    # each label's bytes in a row of a table as wide as the longest: the rows' labels are gathered whole, then
    # the padding dropped
    table = np.zeros((len(words), int(sizes.max()) if len(words) else 1), dtype=np.uint8)
    for k, w in enumerate(words):
        table[k, :len(w)] = np.frombuffer(w, dtype=np.uint8)
    lengths = sizes[codes]
    offsets = np.zeros(len(codes) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offsets[1:])
    data = table[codes][np.arange(table.shape[1]) < lengths[:, None]]
    return pa.Array.from_buffers(pa.string(), len(codes),
                                 [None, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(data)])


def _numpy_of(array) -> np.ndarray:
    """A numeric Arrow array (or chunked array) as numpy, null as NaN; other types through pyarrow."""
    import pyarrow as pa

    if isinstance(array, pa.ChunkedArray):
        array = array.combine_chunks()
    if not (pa.types.is_floating(array.type) or pa.types.is_integer(array.type)):
        return array.to_numpy(zero_copy_only=False)
    validity, data = array.buffers()
    kind = "f" if pa.types.is_floating(array.type) else "i" if pa.types.is_signed_integer(array.type) else "u"
    dtype = np.dtype(f"{kind}{array.type.bit_width // 8}")
    values = np.frombuffer(data, dtype=dtype, count=len(array) + array.offset)[array.offset:]
    if array.null_count == 0:
        return values
    bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")
    present = bits[array.offset:array.offset + len(array)].astype(bool)
    return np.where(present, values, np.nan)


def trajectory_files(run_dir: Path) -> list[Path]:
    """The trajectory files of a run folder, the one to read first (Parquet) first."""
    run_dir = Path(run_dir)
    return [p for p in (run_dir / "trajectories.parquet", run_dir / "trajectories.csv") if p.is_file()]


#: Files checked already in this process: (path, size, mtime) -> True.
_VERIFIED: dict[tuple, bool] = {}


def verify_trajectory_file(path: Path) -> None:
    """A trajectory file that is what its run wrote, or :class:`FolderProblem` in one line.

    Its SHA-256 must be the one its folder's ``summary.json`` records; a file the summary has no
    record of (an older run, ``export``'s CSV) is checked by what can be: a Parquet file's footer.
    """
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key in _VERIFIED:
        return
    recorded = _recorded_digest(path)
    if recorded is not None and file_sha256(path) != recorded:
        raise FolderProblem(f"{path}: its bytes differ from the SHA-256 that {SUMMARY} records: the file was "
                            "corrupted or cut short after the run; run the scenario again")
    if recorded is None and path.suffix == ".parquet":
        _parquet_file(path)
    _VERIFIED[key] = True


def _recorded_digest(path: Path) -> str | None:
    from .summary import SummaryError, read_summary

    try:
        digest = (read_summary(path.parent / SUMMARY).trajectory_sha256 or {}).get(path.name)
    except (SummaryError, AttributeError):
        return None
    return digest if isinstance(digest, str) else None


def _unreadable(path: Path, exc: Exception) -> FolderProblem:
    return FolderProblem(f"{path}: cannot be read as Parquet ({str(exc).splitlines()[0]}): the file is corrupted or "
                         "cut short; run the scenario again")


def _parquet_file(path: Path):
    """The Parquet file, with every page checked against its CRC as it is read."""
    import pyarrow.parquet as papq

    try:
        return papq.ParquetFile(path, page_checksum_verification=True)
    except (OSError, ValueError) as exc:   # ArrowInvalid is a ValueError, an ArrowIOError an OSError
        raise _unreadable(path, exc) from None


def _parquet_reading(path: Path, read):
    """``read()``, with a page that fails its CRC (or is otherwise unreadable) as a FolderProblem."""
    try:
        return read()
    except (OSError, ValueError) as exc:
        raise _unreadable(path, exc) from None


def read_trajectories(run_dir: Path, columns=None):
    """A run folder's trajectories as a DataFrame (``columns``: only those).

    Reads ``trajectories.parquet`` when it exists and pyarrow is installed,
    else ``trajectories.csv``; FileNotFoundError when the folder has neither;
    :class:`FolderProblem` for a file that is not what the run wrote.
    """
    import pandas as pd

    files = trajectory_files(run_dir)
    if not files:
        raise FileNotFoundError(f"{run_dir}: no trajectories.parquet or trajectories.csv")
    wanted = list(columns) if columns is not None else None
    if files[0].suffix == ".parquet" and parquet_available():
        verify_trajectory_file(files[0])
        return _parquet_reading(files[0], lambda: pd.read_parquet(files[0], columns=wanted,
                                                                  page_checksum_verification=True))
    csv = Path(run_dir) / "trajectories.csv"
    if not csv.is_file():
        raise FileNotFoundError(f"{run_dir}: trajectories.parquet needs pyarrow, and there is no trajectories.csv")
    verify_trajectory_file(csv)
    return pd.read_csv(csv, usecols=wanted)


def iter_trajectory_columns(run_dir: Path, columns, chunk_rows: int = CHUNK_ROWS):
    """The given columns of a run folder's trajectories as numpy arrays, in chunks (memory stays flat).

    Yields one dict ``{column: array}`` per chunk; nothing when the folder has no trajectories.
    """
    files = trajectory_files(run_dir)
    if not files:
        return
    if files[0].suffix == ".parquet" and parquet_available():
        verify_trajectory_file(files[0])
        batches = _parquet_file(files[0]).iter_batches(batch_size=chunk_rows, columns=list(columns))
        while (batch := _parquet_reading(files[0], lambda: next(batches, None))) is not None:
            yield {c: _numpy_of(batch.column(c)) for c in columns}
        return
    csv = Path(run_dir) / "trajectories.csv"
    if csv.is_file():
        import pandas as pd

        verify_trajectory_file(csv)
        for chunk in pd.read_csv(csv, usecols=list(columns), chunksize=chunk_rows):
            yield {c: chunk[c].to_numpy() for c in columns}


def export_csv(run_dir: Path, path: Path | None = None) -> Path:
    """Write a run folder's ``trajectories.parquet`` as CSV (``path``: default ``trajectories.csv`` beside it).

    Row group by row group, so memory stays flat; the text is the one
    ``[output] csv = true`` writes during the run.  Written through the
    atomic writer (:func:`~sumo_platoon.io.files.write_with`): a failure,
    a corrupted page or a signal leaves no part file and no CSV.
    """
    import pyarrow.csv as pacsv

    source = Path(run_dir) / "trajectories.parquet"
    if not source.is_file():
        raise FileNotFoundError(f"{run_dir}: no trajectories.parquet to export")
    verify_trajectory_file(source)
    path = Path(path) if path is not None else source.with_suffix(".csv")
    parquet = _parquet_file(source)
    schema = parquet.schema_arrow

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            out.write((",".join(schema.names) + "\n").encode())
            with pacsv.CSVWriter(out, schema, write_options=pacsv.WriteOptions(include_header=False)) as writer:
                for k in range(parquet.num_row_groups):
                    writer.write_table(_parquet_reading(source, lambda: parquet.read_row_group(k)))

    write_with(path, write)
    return path

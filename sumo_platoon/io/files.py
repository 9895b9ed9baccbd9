"""Run-folder files: atomic writes of JSON, CSV and text, and what holds signals back meanwhile.

A file is written under a temporary name (``NAME.<pid>.part``), flushed to
disk and renamed when complete, so a file under its final name is never half
written.  A write that fails removes its part file and raises
:class:`OutputError` naming the file (a full disk, a file-size limit).
"""
from __future__ import annotations

import contextlib
import csv
import errno
import hashlib
import json
import math
import os
import re
import signal
from pathlib import Path

import numpy as np

from .interrupts import handled_by

#: errno values of a disk that is full: no space, a file-size limit (RLIMIT_FSIZE), a quota.
DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
#: errno values of a folder that may not be written: no permission, an immutable folder, a read-only mount.
READ_ONLY = (errno.EACCES, errno.EPERM, errno.EROFS)


class OutputError(OSError):
    """A run-folder file that could not be written; ``str`` names the file and the system's reason."""

    def __init__(self, name: str, exc: OSError):
        number = exc.errno
        if number is None:   # pyarrow says the system's errno only in its text: "... Detail: [errno 28] ..."
            found = re.search(r"\[errno (\d+)\]", str(exc))
            number = int(found.group(1)) if found else None
        super().__init__(number, os.strerror(number) if number else (exc.strerror or str(exc)))
        self.name = name

    def __str__(self) -> str:
        return f"cannot write {self.name}: {self.strerror}"

    @property
    def disk_full(self) -> bool:
        return self.errno in DISK_FULL

    @property
    def read_only(self) -> bool:
        """The folder may not be written (a mistake in what the command was asked, not a failure)."""
        return self.errno in READ_ONLY


def part_path(path: Path) -> Path:
    """The temporary name a file is written under before it gets its own."""
    path = Path(path)
    return path.with_name(f"{path.name}.{os.getpid()}.part")


#: Folders whose every file is flushed to disk when they are committed (the staging folders of
#: :class:`~sumo_platoon.io.transaction.FolderTransaction`): a file written in one is flushed then, with all the
#: others at once, not one by one as it is written.  A staging folder that never gets committed is thrown away,
#: so flushing its files earlier would keep nothing more.
_FLUSHED_AT_COMMIT: set[str] = set()


def flushed_at_commit(folder: Path, yes: bool = True) -> None:
    """Say (or unsay, ``yes=False``) that every file below ``folder`` will be flushed to disk by its commit."""
    key = os.path.abspath(folder) + os.sep
    if yes:
        _FLUSHED_AT_COMMIT.add(key)
    else:
        _FLUSHED_AT_COMMIT.discard(key)


def fsync_file(path: Path) -> None:
    """Flush one file's data to disk (inside a staging folder: when the folder is committed)."""
    if _FLUSHED_AT_COMMIT and os.path.abspath(path).startswith(tuple(_FLUSHED_AT_COMMIT)):
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def discard(path: Path) -> None:
    """Remove a part file, if it is there."""
    try:
        os.unlink(path)
    except OSError:
        pass


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, as hex."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_with(path: Path, write) -> None:
    """The one atomic writer: ``write(tmp)`` writes a part file, which is flushed and renamed to ``path``.

    On any failure or signal the part file is removed; an I/O error is an
    :class:`OutputError` naming the file.
    """
    path = Path(path)
    tmp = part_path(path)
    try:
        write(tmp)
        fsync_file(tmp)
        os.replace(tmp, path)
    except OutputError:
        discard(tmp)
        raise
    except OSError as exc:
        discard(tmp)
        raise OutputError(path.name, exc) from None
    except BaseException:
        discard(tmp)
        raise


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
    """Write JSON atomically (temporary file, flushed, then renamed)."""
    text = json.dumps(_clean(data), indent=2, sort_keys=False) + "\n"
    write_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_csv(path: Path, table) -> None:
    """Write a table as CSV atomically: a DataFrame (through pandas), or any ``items()`` of equal-length columns.

    Columns are written as pandas writes them: floats in their shortest exact
    form (``repr``), NaN and None as empty cells, booleans as True/False, text
    quoted only where it holds a comma, a quote or a line break.
    """
    if hasattr(table, "to_csv"):
        write_with(path, lambda tmp: table.to_csv(tmp, index=False))
        return
    columns = [(str(name), list(values)) for name, values in table.items()]

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            out = csv.writer(f, lineterminator="\n")
            out.writerow([name for name, _ in columns])
            out.writerows(zip(*[map(_cell, values) for _, values in columns]))

    write_with(path, write)


def _cell(value) -> str:
    """One CSV cell, as pandas writes it."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (float, np.floating)):
        return "" if value != value else repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


def read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    """A CSV file as ``{column: numpy array}``, without pandas: whole numbers as int, other numbers as
    float (empty cells NaN), True/False as bool, anything else as text."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    names, body = rows[0], rows[1:]
    return {name: _parse_column([r[j] if j < len(r) else "" for r in body]) for j, name in enumerate(names)}


def _parse_column(cells: list[str]) -> np.ndarray:
    filled = [c for c in cells if c != ""]
    if filled and all(c in ("True", "False") for c in filled) and len(filled) == len(cells):
        return np.array([c == "True" for c in cells])
    for kind in (int, float):
        try:
            values = [kind(c) if c != "" else np.nan for c in cells]
        except ValueError:
            continue
        if kind is int and len(filled) < len(cells):
            continue   # a missing whole number makes the column float, as in pandas
        return np.array(values, dtype=np.int64 if kind is int else float)
    return np.array(cells, dtype=object)


def write_text(path: Path, text: str) -> None:
    """Write text atomically."""
    write_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_parquet(path: Path, df) -> None:
    """Write a DataFrame as Parquet atomically (needs pyarrow)."""
    write_with(path, lambda tmp: df.to_parquet(tmp, index=False))


def write_bytes(path: Path, data: bytes) -> None:
    """Write bytes (a PNG) atomically."""
    write_with(path, lambda tmp: tmp.write_bytes(data))


@contextlib.contextmanager
def signals_deferred():
    """Hold SIGINT/SIGTERM back while a chunk is written, so a file never ends mid-chunk.

    Python's handlers run in the main thread whichever thread the signal hits
    (Arrow's writer calls back into Python), so they are swapped for one that
    only notes the signal; it is raised again, to the old handler, when the block ends.
    """
    caught: list[int] = []
    try:
        with handled_by(lambda signum, frame: caught.append(signum)):
            yield
    finally:
        if caught:
            signal.raise_signal(caught[0])


def parquet_installed() -> bool:
    """Whether pyarrow can be imported, without importing it (0.1-0.3 s that a run's start need not wait for)."""
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None


def parquet_available() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True

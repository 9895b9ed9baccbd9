"""Reading a run folder's files back (its trajectories: :mod:`.trajectories`).

Each reader takes the folder and a file name; a missing file raises
:class:`MissingRunFile`, which names both, so a command can report it in one line.

:func:`check_folder` is the one check a command makes of a folder it reads
(``validate``, ``report``, ``plot``, ``export``, ``check --run``): one line
per problem, :class:`FolderProblem`, before the command does anything.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from .summary import Summary, SummaryError, read_summary

#: The files of a run folder read back by the report and the figures (README, "The run folder").
SUMMARY, SCENARIO, PROFILE = "summary.json", "scenario.json", "profile.csv"
VALIDATION, INTERVALS, LAYOUT = "validation.csv", "detectors.csv", "detectors.json"
PROFILE_CHANGES = "profile_changes.csv"
#: The table of a ``sumo-platoon compare`` folder, one row per model.
COMPARISON = "comparison.csv"


class MissingRunFile(FileNotFoundError):
    """A file a run folder should hold is not there."""

    def __init__(self, run_dir, name: str):
        super().__init__(f"{run_dir}: no {name}")
        self.run_dir, self.name = Path(run_dir), name


def has(run_dir, name: str) -> bool:
    """Whether the folder holds the file ``name``."""
    return (Path(run_dir) / name).is_file()


def _path(run_dir, name: str) -> Path:
    if not has(run_dir, name):
        raise MissingRunFile(run_dir, name)
    return Path(run_dir) / name


def read_json(run_dir, name: str) -> dict:
    """A JSON file of the folder (``summary.json``, ``scenario.json``, ``detectors.json``)."""
    return json.loads(_path(run_dir, name).read_text(encoding="utf-8"))


def read_table(run_dir, name: str):
    """A CSV file of the folder as a DataFrame (``profile.csv``, ``validation.csv``, ``detectors.csv``, ...)."""
    import pandas as pd

    return pd.read_csv(_path(run_dir, name))


# --- the one check of a folder a command reads ------------------------------------------------------------
#: The marker file of each kind of folder a command writes, as the reader tells them apart.
MARKERS = {"run": SUMMARY, "compare": COMPARISON, "sweep": "sweep.json", "init": "scenario.toml"}
#: What each kind is called in a message.
KIND_NAMES = {"run": "run folder", "compare": "compare folder", "sweep": "sweep folder", "init": "scenario folder"}
#: The statuses of sumo-platoon 0.2.0's summary.json, before ``failed`` with a ``reason`` (docs/run-folders.md).
OLD_STATUSES = ("collision", "vehicle_lost", "sumo_error", "plugin_error", "error")
#: The statuses a finished run of this version has.
STATUSES = ("completed", "failed", "interrupted")


class FolderProblem(Exception):
    """A folder a command cannot read, or write into, as asked: ``problems`` has one line for each thing wrong."""

    def __init__(self, problems):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("; ".join(self.problems))


class Checked:
    """A folder :func:`check_folder` accepted: its kind, its summary (a run folder) and notes worth a line."""

    def __init__(self, path: Path, kind: str, summary: Summary | None, notes: list[str]):
        self.path, self.kind, self.summary, self.notes = path, kind, summary, notes


def kind_of(folder: Path) -> str | None:
    """run, compare, sweep or init (a scenario ``init`` wrote), by the marker file the folder holds; None: none."""
    for kind, marker in MARKERS.items():
        if (folder / marker).is_file():
            return kind
    return "sweep" if (folder / "cases").is_dir() else None


def check_folder(folder, accept=("run",), needs: dict | None = None, writes: str = "") -> Checked:
    """The one check of a folder a command reads: :class:`FolderProblem` with one line per problem, or :class:`Checked`.

    ``accept``: the kinds the command reads (``run``, ``compare``); ``needs``: files it cannot do without,
    each with what to do when it is missing; ``writes``: what it writes into the folder (a read-only folder
    is then refused).  A run folder must hold a finished run of this version: not one a run is writing,
    not the ``running`` summary of a run killed hard, not 0.2.0's statuses.  A run that failed or was
    interrupted is read, with a note.
    """
    folder = Path(folder)
    what = " or ".join(KIND_NAMES[k].split()[0] for k in accept) + " folder"
    kind = _kind_accepted(folder, accept, what)
    _not_locked(folder)
    summary = _summary(folder) if kind == "run" else None
    notes = _status_notes(folder, summary) if kind == "run" else []
    problems = []
    for name, hint in (needs or {}).items():
        if not (folder / name).is_file():
            problems.append(f"{folder}: has no {name}" + (f"; {hint}" if hint else ""))
    if writes and not os.access(folder, os.W_OK):
        problems.append(f"{folder}: is read-only, and this command writes {writes} into it")
    if problems:
        raise FolderProblem(problems)
    return Checked(folder, kind, summary, notes)


def _kind_accepted(folder: Path, accept, what: str) -> str:
    """The folder's kind, if the command reads it; else the one line that says what it is instead."""
    if not folder.exists():
        raise FolderProblem(f"{folder}: is a broken symbolic link" if folder.is_symlink() else f"{folder}: no such folder")
    if not folder.is_dir():
        raise FolderProblem(f"{folder}: is a file, not a {what}")
    try:
        entries = sorted(p.name for p in folder.iterdir())
    except OSError as exc:
        raise FolderProblem(f"{folder}: cannot be read ({exc.strerror})") from None
    if not entries:
        raise FolderProblem(f"{folder}: is an empty folder, not a {what} (no {SUMMARY})")
    kind = kind_of(folder)
    if kind in accept:
        return kind
    if kind == "compare":
        inside = next((e for e in entries if (folder / e / SUMMARY).is_file()), "MODEL")
        raise FolderProblem(f"{folder}: is a compare folder ({COMPARISON}), not a {what}: give one of its "
                            f"models' folders, e.g. {folder / inside}")
    if kind == "sweep":
        cases = sorted(p.name for p in (folder / "cases").glob("*") if (p / SUMMARY).is_file())
        raise FolderProblem(f"{folder}: is a sweep folder, not a {what}: give one of its cases, e.g. "
                            f"{folder / 'cases' / (cases[0] if cases else 'CASE')}")
    if kind == "init":
        raise FolderProblem(f"{folder}: holds a scenario ({MARKERS['init']}) but no run: run it first, "
                            f"sumo-platoon run {folder / MARKERS['init']} --out {folder / 'run'}")
    raise FolderProblem(f"{folder}: is not a {what} (no {SUMMARY})")


def _not_locked(folder: Path) -> None:
    """Refuse a folder whose lock a live process holds (a run or ``validate`` is writing it)."""
    from .transaction import lock_holder

    holder = lock_holder(folder)
    if holder is not None:
        raise FolderProblem(f"{folder}: a run (pid {holder}) is writing this folder; wait for it to end")


def _summary(folder: Path) -> Summary:
    try:
        return read_summary(folder / SUMMARY)
    except SummaryError as exc:
        raise FolderProblem(str(exc)) from None


def _status_notes(folder: Path, summary: Summary) -> list[str]:
    """Refuse a run still going or of an older version; the note for one that did not complete."""
    status = summary.status
    if status == "running":
        raise FolderProblem(f"{folder}: its {SUMMARY} says \"running\" (phase {summary.phase or '?'}) and no "
                            "process is writing it: a run killed hard left it; run the scenario again")
    if status in OLD_STATUSES or status not in STATUSES:
        raise FolderProblem(f"{folder}: its {SUMMARY} is from an older version (status {status!r}, sumo-platoon "
                            "0.2.0 or before): run the scenario again with this version")
    if status != "completed":
        how = "was interrupted" if status == "interrupted" else "failed"
        return [f"{folder}: the run {how} ({summary.reason or '?'}): {summary.cause or '?'}"]
    return []

"""Reading a run folder's files back (its trajectories: :mod:`.trajectories`).

Each reader takes the folder and a file name; a missing file raises
:class:`MissingRunFile`, which names both, so a command can report it in one line.
"""
from __future__ import annotations

import json
from pathlib import Path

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

"""Readers for the files of a run folder (see README, "The run folder").

Each reader takes the folder and returns plain Python or pandas objects; a
missing file raises :class:`MissingRunFile`, which names the folder and the file.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

SUMMARY, SCENARIO, PROFILE = "summary.json", "scenario.json", "profile.csv"
VALIDATION, INTERVALS, PASSAGES, LAYOUT = "validation.csv", "detectors.csv", "passages.csv", "detectors.json"
TRAJECTORIES_PARQUET, TRAJECTORIES_CSV = "trajectories.parquet", "trajectories.csv"
PROFILE_CHANGES = "profile_changes.csv"
COMPARISON = "comparison.csv"


class MissingRunFile(FileNotFoundError):
    """A file a run folder should hold is not there."""

    def __init__(self, run_dir: Path, name: str):
        super().__init__(f"{run_dir}: no {name}")
        self.run_dir, self.name = Path(run_dir), name


def _path(run_dir, name: str) -> Path:
    path = Path(run_dir) / name
    if not path.is_file():
        raise MissingRunFile(Path(run_dir), name)
    return path


def has(run_dir, name: str) -> bool:
    """Whether the folder holds the file ``name``."""
    return (Path(run_dir) / name).is_file()


def read_trajectories(run_dir, columns) -> pd.DataFrame:
    """The logged trajectories, only ``columns``: from Parquet when the folder has it, else from CSV.

    ``mode`` comes back as strings whichever file it is read from.
    """
    cols = list(columns)
    pq = Path(run_dir) / TRAJECTORIES_PARQUET
    if pq.is_file():
        frame = pd.read_parquet(pq, columns=cols)
    else:
        frame = pd.read_csv(_path(run_dir, TRAJECTORIES_CSV), usecols=cols)[cols]
    if "mode" in frame.columns:
        frame["mode"] = frame["mode"].astype(object)
    return frame


def read_summary(run_dir) -> dict:
    """``summary.json``: the run's status, figures, ``theorem`` and ``validation``."""
    return json.loads(_path(run_dir, SUMMARY).read_text(encoding="utf-8"))


def read_scenario(run_dir) -> dict:
    """``scenario.json``: the fully resolved scenario."""
    return json.loads(_path(run_dir, SCENARIO).read_text(encoding="utf-8"))


def read_profile(run_dir) -> pd.DataFrame:
    """``profile.csv``: v_d's knots ``x`` [m], ``v_desired`` [m/s]."""
    return pd.read_csv(_path(run_dir, PROFILE))


def read_validation(run_dir) -> pd.DataFrame:
    """``validation.csv``: one row per detector (and platoon) of the steady-state check."""
    return pd.read_csv(_path(run_dir, VALIDATION))


def read_intervals(run_dir) -> pd.DataFrame:
    """``detectors.csv``: SUMO's aggregation intervals, one row per detector per interval."""
    return pd.read_csv(_path(run_dir, INTERVALS))


def read_passages(run_dir) -> pd.DataFrame:
    """``passages.csv``: one row per vehicle per instant loop (``detector``, ``vehicle``, ``enter``, ``leave``)."""
    return pd.read_csv(_path(run_dir, PASSAGES))


def read_layout(run_dir) -> dict:
    """``detectors.json``: the detectors' places and each platoon's ids, initial positions, T and knots."""
    return json.loads(_path(run_dir, LAYOUT).read_text(encoding="utf-8"))


def read_comparison(compare_dir) -> pd.DataFrame:
    """``comparison.csv`` of a ``sumo-platoon compare`` folder: one row per model."""
    return pd.read_csv(_path(compare_dir, COMPARISON))

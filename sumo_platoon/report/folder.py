"""What the report and the figures need from a run folder, read once through :mod:`sumo_platoon.io`.

A file the folder lacks (detectors off, no trajectories logged, a run that
stopped early, a validation.csv older than the verdicts) becomes a note to
show, not an error; only a folder without ``summary.json`` is refused.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis import passage, verdicts
from ..analysis.theorem import DELTA_COLUMNS, delta_by_vehicle, step_tolerance
from ..control.profile import SpeedProfile
from ..io import run_folder as rf
from ..io.summary import read_summary
from ..io.trajectories import read_trajectories

#: Trajectory columns the figures and the check of Lemma 1 use.
FIGURE_COLUMNS = list(dict.fromkeys(["time", "index", "x", "speed", "headway", "mode", "v_desired", *DELTA_COLUMNS]))


class RunFolder:
    """One run folder: summary, scenario, v_d, trajectories, validation and detector intervals, with notes.

    ``notes`` are ``(kind, text)`` pairs, ``kind`` "bad" for a run that did not complete.
    Raises :class:`~sumo_platoon.io.run_folder.MissingRunFile` without ``summary.json``.
    """

    def __init__(self, run_dir):
        self.dir = Path(run_dir)
        self.summary = read_summary(self.dir / rf.SUMMARY) if rf.has(self.dir, rf.SUMMARY) else \
            rf.read_json(self.dir, rf.SUMMARY)   # the reader's line, or MissingRunFile
        self.scenario = rf.read_json(self.dir, rf.SCENARIO) if rf.has(self.dir, rf.SCENARIO) else {}
        self.profile = None
        if rf.has(self.dir, rf.PROFILE):
            knots = rf.read_table(self.dir, rf.PROFILE)
            self.profile = SpeedProfile(knots["x"].to_numpy(float), knots["v_desired"].to_numpy(float))
        self.notes: list[tuple[str, str]] = []
        self._status_note()
        self.traj = self._trajectories()
        self.validation = self._validation()
        self.intervals = rf.read_table(self.dir, rf.INTERVALS) if rf.has(self.dir, rf.INTERVALS) else None
        self._per_vehicle = None

    # --- reading ---------------------------------------------------------------------------------
    def _status_note(self) -> None:
        s = self.summary
        end = self.scenario.get("simulation", {}).get("end")
        if s.get("status") == "running":
            self.notes.append(("bad", "summary.json still says \"running\": the run was killed before it could "
                                      "finish; what it wrote is shown as it is."))
        elif s.get("status") not in (None, "completed"):
            cause = f" ({s['cause']})" if s.get("cause") else ""
            self.notes.append(("bad", f"The run stopped early: status {s.get('status')}{cause}, at t = "
                                      f"{_fmt(s.get('time_reached'), '.1f')} s of {_fmt(end, '.1f')} s."))

    def _trajectories(self):
        try:
            traj = read_trajectories(self.dir, FIGURE_COLUMNS)
        except (FileNotFoundError, ValueError, KeyError) as exc:
            self.notes.append(("", f"No trajectories to draw ({exc}): the headway, speed, time-space, branch and "
                                   "Lemma 1 figures need them."))
            return None
        if traj.empty:
            self.notes.append(("", "No trajectories were logged ([output] vehicles = [] or no steps): the "
                                   "headway, speed, time-space, branch and Lemma 1 figures need them."))
            return None
        traj["mode"] = traj["mode"].astype("category")   # a few labels in many rows
        return traj

    def _validation(self):
        if not rf.has(self.dir, rf.VALIDATION):
            enabled = self.scenario.get("detectors", {}).get("enabled", True)
            self.notes.append(("", "Detectors were disabled in this run ([detectors] enabled = false): no "
                                   "validation table and no flow-density diagram." if not enabled else
                                   "This folder has no validation.csv: no validation table and no flow-density "
                                   "diagram."))
            return None
        table = rf.read_table(self.dir, rf.VALIDATION)
        if "verdict" not in table.columns:
            self.notes.append(("bad", f"validation.csv was written before the verdicts: run `sumo-platoon validate "
                                      f"{self.dir}` to judge its detectors."))
            return None
        unreached = int((table["verdict"] == verdicts.NOT_REACHED).sum())
        if unreached:
            self.notes.append(("", f"Detectors: {verdicts.worst(table['verdict'])}; {unreached} of {len(table)} "
                                   "not reached. The platoon had not passed them completely when the run ended at "
                                   f"{_fmt(self.summary.get('time_reached'), '.1f')} s, so they are not judged."))
        return table

    # --- what the figures need ------------------------------------------------------------------------
    @property
    def time_headway(self) -> float:
        return float(self.summary.get("time_headway") or self.scenario.get("platoon", {}).get("time_headway"))

    @property
    def law_drives(self) -> bool:
        """Whether the paper's law drove the platoon (a branch other than SUMO's model was logged)."""
        return self.traj is not None and bool({str(m) for m in self.traj["mode"].dropna().unique()} - {"sumo"})

    @property
    def has_kinks(self) -> bool:
        return self.profile is not None and bool(passage.kinks(self.profile).size)

    def v_range(self) -> tuple[float, float]:
        return (self.profile.v_min, self.profile.v_max) if self.profile is not None else (np.nan, np.nan)

    def per_vehicle(self):
        """:func:`~sumo_platoon.analysis.theorem.delta_by_vehicle` of the logged trajectories (None without)."""
        if self.traj is None:
            return None
        if self._per_vehicle is None:
            self._per_vehicle = delta_by_vehicle([{c: self.traj[c].to_numpy() for c in DELTA_COLUMNS}])
        return self._per_vehicle

    def step_tolerance(self) -> float:
        th = self.summary.get("theorem") or {}
        return step_tolerance(float(self.summary.get("step_length") or 0.0), float(th.get("v_sup", 0.0)),
                              float(th.get("lipschitz", 0.0)))

    def last_vehicle(self):
        """The last vehicle's trajectory (the highest index), None without trajectories."""
        if self.traj is None:
            return None
        return self.traj[self.traj["index"] == self.traj["index"].max()]


def _fmt(v, fmt: str) -> str:
    try:
        return format(float(v), fmt)
    except (TypeError, ValueError):
        return "-"

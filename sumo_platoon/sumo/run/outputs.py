"""The outputs of a run while it goes: the trajectory log, and the checks of SUMO's own files after it.

:class:`TrajectoryLog` writes every ``log_every``-th step of the chosen vehicles.  Vehicle and edge ids go to
the writer as integer codes (into every platoon's ids, and into the kernel's list of edges seen): no strings
are built per step; the lanes come from a :class:`~sumo_platoon.sumo.step.lanes.LaneTracker`.  ``deltas``
keeps Lemma 1's figures of the rows written (:class:`~sumo_platoon.analysis.theorem.DeltaByVehicle`).
"""
from __future__ import annotations

from operator import attrgetter
from pathlib import Path

import numpy as np

from ...analysis.theorem import DeltaByVehicle
from ...control.delay import SOURCE_NAMES
from ...control.law import MODE_NAMES
from ...io.trajectories import TrajectoryWriter
from ...scenario import OutputTable
from ..step.lanes import LaneTracker


class TrajectoryLog:
    """Every ``log_every``-th step of the chosen vehicles into the trajectory files.

    A step's state is kept as it is (its arrays are not changed after the step) with the lanes of its
    vehicles; the columns are assembled once per chunk of rows, then written.

    Parameters
    ----------
    out_dir : Path
        The run's (staging) folder.
    output : OutputTable
        ``[output]``: which vehicles, how often, Parquet and/or CSV.
    platoons : list of PreparedPlatoon
        The platoons, in the fleet's order (their ids and route geometries).
    kernel : SumoKernel
    estimate : bool
        Write the ``estimate`` column (delay compensation).
    """

    def __init__(self, out_dir: Path, output: OutputTable, platoons: list, kernel, estimate: bool = False,
                 names: list | None = None, traffic: bool = False):
        sizes = [len(pp.ids) for pp in platoons]
        self.every = int(output.log_every)
        masks = [_log_selection(output, n) for n in sizes]
        self.traffic = traffic   # the automated vehicles are logged too
        self.enabled = any(m is None or m.any() for m in masks) or traffic
        self.mask = _joined(masks, sizes) if sizes else None
        self.lanes = LaneTracker(kernel, [pp.geometry for pp in platoons], sizes,
                                 [pp.config.change_lanes for pp in platoons]) if sizes else None
        names = names if names is not None else [str(i) for pp in platoons for i in pp.ids]
        self.platoon_vehicles = sum(sizes)
        self.deltas = DeltaByVehicle(names[:self.platoon_vehicles])
        extra = (["estimate"] if estimate else []) + (["platoon"] if traffic else [])
        self.writer = TrajectoryWriter(out_dir, parquet=output.parquet, csv=output.csv,
                                       categories={"mode": MODE_NAMES, "estimate": SOURCE_NAMES},
                                       labels={"vehicle": names, "edge": kernel.lane_edges},
                                       extra=extra, on_chunk=self._chunk)
        self.kernel = kernel
        self.estimate = estimate
        self._steps: list = []           # (state, rows, lane codes) of the steps not written yet
        self._rows = 0                   # rows they hold
        self._selection = (None, None, None)   # (the state's numbers, rows chosen, their numbers)
        self._fixed = (None, None)             # (the state's bounds, its platoon rows' numbers)

    def _chunk(self, cols: dict) -> None:
        """Lemma 1's figures of the scenario platoons' rows of a chunk."""
        if self.traffic:
            keep = cols["vehicle"] < self.platoon_vehicles
            if not keep.any():
                return
            cols = {k: cols[k][keep] for k in ("vehicle", "index", "e1", "e2", "mode", "time")}
        self.deltas.add(cols["vehicle"], cols["index"], cols["e1"], cols["e2"], cols["mode"], cols["time"])

    def log(self, kernel, state, step: int) -> None:
        """Log the fleet's step ``step`` (every ``log_every``-th): its platoons' chosen vehicles, and with ``traffic``
        every automated vehicle (the rows after the platoons')."""
        if not (self.enabled and step % self.every == 0):
            return
        fixed = state.fixed
        if self.lanes is not None and fixed:
            if fixed == state.ids.size and self.mask is None:
                self._keep(state, None, self.lanes.codes(state.number, state.ids, state.x))
            else:
                numbers = self._platoon_numbers(state)
                rows, numbers = (np.arange(fixed), numbers) if self.mask is None else self._chosen(numbers)
                if rows.size:
                    self._keep(state, rows, self.lanes.codes(numbers, state.ids[rows], state.x[rows]))
        if self.traffic and fixed < state.ids.size:
            rows = None if not fixed else np.arange(fixed, state.ids.size)
            self._keep(state, rows, state.lane_codes[fixed:])

    def _platoon_numbers(self, state):
        """The numbers of a step's platoon rows, the same array while the platoons' rows stay the same."""
        key, numbers = self._fixed
        if key is not state.bounds:
            numbers = state.number[:state.fixed].copy()
            self._fixed = (state.bounds, numbers)
        return numbers

    def _keep(self, state, rows, codes) -> None:
        self._steps.append((state, rows, codes))
        self._rows += codes.size
        if self._rows >= self.writer.chunk_rows:
            self.push()

    def _chosen(self, numbers):
        """The rows of the chosen vehicles among a step's ``numbers``, and their numbers (kept while the fleet's
        members stay the same)."""
        key, rows, chosen = self._selection
        if key is not numbers:
            rows = np.flatnonzero(self.mask[numbers - 1])
            chosen = numbers[rows]
            self._selection = (numbers, rows, chosen)
        return rows, chosen

    def push(self) -> None:
        """Write the steps kept so far as one chunk of rows."""
        if not self._steps:
            return
        steps, self._steps, self._rows = self._steps, [], 0
        self.writer.append(assemble(steps, self.kernel, self.estimate, self.traffic))

    def close(self) -> None:
        """Write what is kept, then close the files (they get their names)."""
        try:
            self.push()
        finally:
            self.writer.close()


def assemble(steps, kernel, estimate: bool = False, platoon: bool = False) -> dict:
    """The trajectory columns of logged steps ``(state, rows, lane codes)``, ``vehicle`` and ``edge`` as the
    writer's codes (``number - 1``, and the kernel's lane codes); ``rows`` None: every vehicle of the state."""
    every = all(rows is None for _, rows, _ in steps)

    def column(get):
        if every:   # each step's whole arrays (attrgetter: no Python call per step)
            return np.concatenate(list(map(get, [st for st, _, _ in steps])))
        return np.concatenate([get(st) if rows is None else get(st)[rows] for st, rows, _ in steps])

    counts = [codes.size for _, _, codes in steps]
    edge = np.concatenate([codes for _, _, codes in steps])
    cols = {"time": np.repeat([st.time for st, _, _ in steps], counts),
            "vehicle": column(attrgetter("position")) - 1, "index": column(attrgetter("index")),
            "x": column(attrgetter("x")), "speed": column(attrgetter("speed")),
            "accel": column(attrgetter("feedback.accel")), "mode": column(attrgetter("feedback.mode")),
            "e1": column(attrgetter("feedback.speed_error")), "e2": column(attrgetter("feedback.spacing_error")),
            "v_desired": column(attrgetter("v_desired")), "headway": column(attrgetter("headway")),
            "gap": column(attrgetter("gap"))}
    if estimate:
        cols["estimate"] = column(lambda st: st.estimate if st.estimate is not None
                                  else np.zeros(st.ids.size, dtype=np.int8))
    if platoon:
        cols["platoon"] = column(lambda st: st.platoon if st.platoon is not None
                                 else np.full(st.ids.size, -1, dtype=np.int64))
    return cols | {"edge": edge, "lane": kernel.lane_indices(edge)}


def _joined(masks: list, sizes: list):
    """The masks of consecutive platoons as one (None: every vehicle of every one of them)."""
    if all(m is None for m in masks):
        return None
    return np.concatenate([np.ones(n, dtype=bool) if m is None else m for m, n in zip(masks, sizes)])


def _log_selection(output: OutputTable, n: int):
    """Boolean mask over a platoon of n of the vehicles to log (None: all)."""
    if output.vehicles is None:
        return None
    mask = np.zeros(n, dtype=bool)
    chosen = np.asarray(output.vehicles, dtype=int)
    mask[chosen[chosen <= n] - 1] = True
    return mask


#: XML files of a run folder that sumo_platoon writes itself (atomically): the rest are SUMO's outputs.
OWN_XML = ("network.net.xml", "platoon.rou.xml", "detectors.add.xml")


def cut_short_outputs(out_dir: Path) -> list[str]:
    """SUMO's XML outputs in a folder that do not end with a closing tag (SUMO stopped writing them midway)."""
    short = []
    for path in sorted(Path(out_dir).glob("*.xml")):
        if path.name in OWN_XML:
            continue
        with open(path, "rb") as f:
            f.seek(max(0, path.stat().st_size - 4096))
            tail = f.read().rstrip()
        last = tail.rsplit(b"\n", 1)[-1].strip()
        if not (last.startswith(b"</") and last.endswith(b">")):
            short.append(path.name)
    return short


def sumo_log_errors(out_dir: Path, most: int = 5) -> list[str]:
    """SUMO's ``Error:`` lines in a run folder's sumo.log (the first ``most``)."""
    try:
        with open(Path(out_dir) / "sumo.log", encoding="utf-8", errors="replace") as f:
            lines = [ln.strip() for ln in f if ln.startswith("Error:")]
    except OSError:
        return []
    return lines[:most]


def profile_frame(profile) -> dict:
    """v_d's knots as the columns of ``profile.csv``."""
    return {"x": profile.knots_x, "v_desired": profile.knots_v}

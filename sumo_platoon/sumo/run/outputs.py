"""The outputs of a run while it goes: the trajectory log, and the checks of SUMO's own files after it.

:class:`TrajectoryLog` writes every ``log_every``-th step of the chosen vehicles.  Vehicle and edge ids go to
the writer as integer codes (into every platoon's ids, and into the kernel's list of edges seen): no strings
are built per step; the lanes come from a :class:`~sumo_platoon.sumo.step.lanes.LaneTracker`.  ``deltas``
keeps Lemma 1's figures of the rows written (:class:`~sumo_platoon.analysis.theorem.DeltaByVehicle`).
"""
from __future__ import annotations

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

    def __init__(self, out_dir: Path, output: OutputTable, platoons: list, kernel, estimate: bool = False):
        sizes = [len(pp.ids) for pp in platoons]
        self.every = int(output.log_every)
        masks = [_log_selection(output, n) for n in sizes]
        self.enabled = any(m is None or m.any() for m in masks)
        self.mask = _joined(masks, sizes)
        self.lanes = LaneTracker(kernel, [pp.geometry for pp in platoons], sizes,
                                 [pp.config.change_lanes for pp in platoons])
        names = [str(i) for pp in platoons for i in pp.ids]
        self.deltas = DeltaByVehicle(names)
        self.writer = TrajectoryWriter(out_dir, parquet=output.parquet, csv=output.csv,
                                       categories={"mode": MODE_NAMES, "estimate": SOURCE_NAMES},
                                       labels={"vehicle": names, "edge": kernel.lane_edges},
                                       extra=["estimate"] if estimate else [], on_chunk=self._chunk)
        self.estimate = estimate

    def _chunk(self, cols: dict) -> None:
        self.deltas.add(cols["vehicle"], cols["index"], cols["e1"], cols["e2"], cols["mode"], cols["time"])

    def log(self, kernel, state, step: int) -> None:
        """Log the fleet's state of step ``step`` (every ``log_every``-th, the chosen vehicles)."""
        if not (self.enabled and step % self.every == 0):
            return
        if self.mask is None:
            self.writer.append(log_columns(state, kernel, lanes=self.lanes, estimate=self.estimate))
        else:
            rows = np.flatnonzero(self.mask[state.number - 1])
            if rows.size:
                self.writer.append(log_columns(state, kernel, rows, self.lanes, self.estimate))


def log_columns(state, kernel, rows=None, lanes=None, estimate: bool = False) -> dict:
    """One step of the fleet as trajectory columns, ``vehicle`` and ``edge`` as the writer's codes.

    ``number - 1`` is the vehicle's code; ``rows`` (positions in the state's arrays) selects the vehicles to
    log; ``lanes``, a :class:`~sumo_platoon.sumo.step.lanes.LaneTracker`, finds their lanes (None: SUMO is
    asked for each).  ``mode`` stays an integer code: the writer turns it into its label once per chunk.
    """
    fb = state.feedback
    cols = {"vehicle": state.position, "index": state.index, "x": state.x, "speed": state.speed, "accel": fb.accel,
            "mode": fb.mode, "e1": fb.speed_error, "e2": fb.spacing_error, "v_desired": state.v_desired,
            "headway": state.headway, "gap": state.gap}
    ids = state.ids
    if estimate:
        cols["estimate"] = state.estimate if state.estimate is not None else np.zeros(ids.size, dtype=np.int8)
    if rows is not None:
        cols = {k: v[rows] for k, v in cols.items()}
        ids = ids[rows]
    ids = ids.tolist()
    codes = kernel.read_lanes(ids) if lanes is None else lanes.codes(cols["vehicle"], ids, cols["x"])
    cols["vehicle"] = cols["vehicle"] - 1
    return {"time": np.full(cols["index"].size, state.time)} | cols | {"edge": codes,
                                                                        "lane": kernel.lane_indices(codes)}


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

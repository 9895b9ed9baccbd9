"""The ``[[scripted]]`` vehicles of a scenario: inserted with the platoons, driven by their profiles in time.

:class:`ScriptedHook` is the run hook every run of a scenario with ``[[scripted]]`` vehicles gets
(:func:`~sumo_platoon.sumo.run.hooks.scenario_hooks`).  It writes their route file (each vehicle inserted
exactly where and as fast as its table says), takes them over (SUMO's speed checks and lane changes off), and
after every SUMO step sets each one's speed for the next step from its profile and starts its lane change
when due.  A lane change is SUMO's continuous one (``--lanechange.duration``) at the vehicle's lateral speed
(its vType's ``maxSpeedLat``): SUMO puts it on the new lane once its centre crosses the line, and from then
on it is what a follower on that lane sees.

What they did goes to ``scripted.csv`` (one row per vehicle and step) and to ``summary.json``'s ``scripted``
entry: when each lane change started and when the vehicle entered the new lane, with the gap and the speeds
at that moment (the time to collision a cut-in test is judged by).
"""
from __future__ import annotations

import math
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ...analysis.table import Table
from ...control.script import LaneChanges, bumper_gap, motions_of
from ...io.files import write_csv, write_text
from ..readouts.contents import COLUMNS
from .hooks import RunHook

#: [s] SUMO's continuous lane change takes this long for a vehicle with no lateral speed of its own (the
#: scripted ones set theirs); a scenario's ``[sumo] options`` may set ``--lanechange.duration`` instead.
LANE_CHANGE_DURATION_S = 2.0
#: [m/s] a scripted vehicle's vType speed limit: far above anything it is told (SUMO caps speeds there).
SCRIPTED_MAX_SPEED = 100.0
ROUTE_FILE = "scripted.rou.xml"
LOG_FILE = "scripted.csv"


class ScriptedHook(RunHook):
    """Inserts, drives and logs the scenario's ``[[scripted]]`` vehicles."""

    def __init__(self):
        self.ids: list[str] = []
        self.rows: list[tuple] = []   # per logged step: (time, x, speed, lane index, lateral) arrays

    def sumo_args(self, p) -> list[str]:
        sc = p.scenario
        self.ids = sc.scripted_ids
        geometry = p.reference.geometry
        x0 = np.array([v.position for v in sc.scripted])
        k, pos = geometry.locate(x0)
        when = repr(float(sc.simulation.begin))
        lines = ["<routes>"]
        for j, v in enumerate(sc.scripted):
            lines.append(f'    <vType id="scripted_type_{j + 1}" length="{v.length!r}" minGap="0" '
                         f'maxSpeed="{SCRIPTED_MAX_SPEED!r}" maxSpeedLat="{v.lateral_speed!r}" accel="1000" '
                         'decel="1000" emergencyDecel="1000" sigma="0" speedDev="0" speedFactor="1"/>')
        for j, (v, vid) in enumerate(zip(sc.scripted, self.ids)):
            edges = escape(" ".join(geometry.edges[k[j]:]))
            lines.append(f'    <vehicle id={quoteattr(vid)} type="scripted_type_{j + 1}" depart="{when}" '
                         f'departPos="{pos[j]:.9f}" departSpeed="{v.speed:.9f}" departLane="{v.lane}" '
                         f'insertionChecks="none"><route edges="{edges}"/></vehicle>')
        lines.append("</routes>")
        path = p.out_dir / ROUTE_FILE
        write_text(path, "\n".join(lines) + "\n")
        args = ["--route-files", str(path)]
        if any(v.change_lane is not None for v in sc.scripted) and not any(
                o.lstrip("-") == "lanechange.duration" for o in sc.sumo.options):
            args += ["--lanechange.duration", repr(LANE_CHANGE_DURATION_S)]
        return args

    def on_start(self, p, kernel) -> None:
        sc = p.scenario
        self.dt = float(sc.simulation.step_length)
        self.x0 = np.array([v.position for v in sc.scripted])
        self.lengths = np.array([v.length for v in sc.scripted])
        self.motion = motions_of(sc.scripted, kernel.time(), [v.speed for v in sc.scripted])
        self.changes = LaneChanges([-1 if v.change_lane is None else v.change_lane for v in sc.scripted],
                                   [v.change_at for v in sc.scripted],
                                   [math.nan if v.change_gap is None else v.change_gap for v in sc.scripted])
        # whom each one's gap is measured to: a platoon member (x = depart point + odometer) or a scripted one
        starts = {vid: float(x) for pp in p.platoons for vid, x in zip(pp.ids, pp.depart_x)}
        lengths = {vid: float(pp.config.vehicle_length) for pp in p.platoons for vid in pp.ids}
        starts |= dict(zip(self.ids, self.x0))
        lengths |= dict(zip(self.ids, self.lengths))
        self.gap_to = [v.gap_to for v in sc.scripted]
        self.target_start = np.array([starts.get(t, math.nan) if t else math.nan for t in self.gap_to])
        self.target_length = np.array([lengths.get(t, math.nan) if t else math.nan for t in self.gap_to])
        self.lane0 = np.array([v.lane for v in sc.scripted])
        self.entered: dict[str, dict] = {}
        self.started: dict[str, float] = {}
        kernel.take_control(self.ids)
        self._drive(kernel)

    def after_step(self, p, kernel, state) -> None:
        self._drive(kernel)

    def _drive(self, kernel) -> None:
        """Log where they are, start the lane changes that are due, set the next step's speeds."""
        t = kernel.time()
        present = set(kernel.vehicle_ids())
        live = [j for j, vid in enumerate(self.ids) if vid in present]
        if not live:
            return
        ids = [self.ids[j] for j in live]
        dist, speed = kernel.read_motion(ids)
        x = self.x0[live] + dist
        lanes = kernel.lane_indices(kernel.read_lanes(ids))
        self.rows.append((np.full(len(ids), t), np.array(ids, dtype=object), x, speed, lanes,
                          kernel.lateral_positions(ids)))
        gaps = np.full(len(self.ids), math.nan)
        targets = [j for j in live if self.gap_to[j] in present]
        if targets:
            tx, tv = kernel.read_motion([self.gap_to[j] for j in targets])
            rows = [live.index(j) for j in targets]
            gaps[targets] = bumper_gap(x[rows], self.lengths[targets], self.target_start[targets] + tx,
                                       self.target_length[targets])
            self._note_entries(t, targets, rows, lanes, gaps, speed, tv)
        due = self.changes.due(t, gaps)
        for j in np.flatnonzero(due).tolist():
            if self.ids[j] in present:
                kernel.change_lanes([self.ids[j]], int(self.changes.target[j]), 1e6)
                self.started[self.ids[j]] = t
        kernel.set_speeds(ids, self.motion.speed(t + self.dt)[live])

    def _note_entries(self, t, targets, rows, lanes, gaps, speed, target_speed) -> None:
        """The first step each changing vehicle is on its new lane: the gap and both speeds then."""
        for j, r, tv in zip(targets, rows, target_speed):
            vid = self.ids[j]
            if vid in self.entered or self.changes.target[j] < 0 or lanes[r] != self.changes.target[j]:
                continue
            closing = float(tv - speed[r])
            self.entered[vid] = {"time": t, "gap_m": float(gaps[j]), "speed_mps": float(speed[r]),
                                 "other_speed_mps": float(tv),
                                 "ttc_s": float(gaps[j] / closing) if closing > 0 else None}

    def after_run(self, p, summary) -> None:
        cols = list(COLUMNS["scripted"])
        if self.rows:
            table = Table({c: np.concatenate([r[k] for r in self.rows]) for k, c in enumerate(cols)})
        else:
            table = Table.from_rows([], cols)
        write_csv(p.out_dir / LOG_FILE, table)
        summary.scripted = {vid: {"lane_change_start_s": self.started.get(vid), "lane_entry": self.entered.get(vid),
                                  "gap_to": self.gap_to[j]} for j, vid in enumerate(self.ids)}


def scenario_hooks(sc) -> list[RunHook]:
    """The hooks a scenario's own tables ask for, whatever hooks a run is given: its ``[[scripted]]`` vehicles."""
    return [ScriptedHook()] if sc.scripted else []

"""The co-simulation: a scenario run in SUMO, from the scenario to the run folder.

:class:`Run` has three phases.  :meth:`Run.start` prepares the scenario
(network, profiles, route file), starts SUMO, inserts the platoons and
attaches their controllers.  :meth:`Run.step` is one step of the loop, in
order:

1. every platoon's controller steps: members, read, compute, apply
   (:meth:`~sumo_platoon.sumo.controller.PlatoonController.step`, exactly the
   step a user's script gets from ``attach_platoon``);
2. the states are folded into the run's statistics and logged;
3. SUMO steps; the hooks see the step; collisions are counted.

:meth:`Run.finish` closes SUMO and the files and writes the summary
(:func:`~sumo_platoon.sumo.summary.build_summary`).  :func:`run_scenario` drives the three inside a
transaction on the run folder (:mod:`sumo_platoon.io.transaction`: a lock, a
staging folder, one move into place) and turns every way a run can end into
a ``status`` of ``completed``, ``failed`` or ``interrupted`` with a
``reason`` (:data:`REASONS`), a ``cause`` and the ``phase`` it ended in.
"""
from __future__ import annotations

import math
import shlex
import sys
import time as wallclock
import traceback
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.metrics import RunningStats
from ..analysis.theorem import DeltaByVehicle
from ..control.delay import SOURCE_NAMES
from ..control.law import MODE_NAMES
from ..control.options import ControlOptions
from ..control.user_law import LawError
from ..control.theorem import assess
from ..io.files import OutputError, write_csv, write_json, write_text
from ..io.interrupts import SignalNote, as_interrupted, signals_raise
from ..io.progress import Progress
from ..io.transaction import FolderTransaction
from ..io.trajectories import TrajectoryWriter
from ..scenario import OutputTable, Scenario
from .batch import PlatoonBatch, steppers
from .command import merge_list_options, relocated_command, sumo_command
from .controller import PlatoonState, paper_controller, sumo_driven_controller
from .detectors import DetectorOutputError
from .gui import BranchColours, GuiOptions
from .hooks import RunHook, default_hooks
from .isolate import run_isolated
from .kernel import SumoError, SumoKernel, messages_to_log_only
from .lanes import LaneTracker
from .models import SUMO_MODELS
from .prepare import PreparedPlatoon, prepare
from .sumocfg import scenario_arguments
from .summary import build_summary, platoon_tables


class VehicleLost(SumoError):
    """A platoon vehicle vanished from SUMO and ``on_vehicle_lost = "stop"``."""


class PluginError(Exception):
    """An exception raised by a run hook (user plugin code) during a run."""

    def __init__(self, hook, exc: BaseException):
        self.hook, self.exc = hook, exc
        super().__init__(f"{type(hook).__name__}: {type(exc).__name__}: {exc}")


class NonFiniteState(RuntimeError):
    """A platoon's state or command is not finite (an overflow): the run cannot go on."""


#: What ``reason`` says for a run that did not complete (``status`` failed or interrupted).
REASONS = {
    "collision": "a collision with on_collision = \"stop\"",
    "vehicle_lost": "a platoon vehicle left SUMO early with on_vehicle_lost = \"stop\"",
    "sumo_error": "SUMO refused a call or failed",
    "plugin_error": "a run hook or a user's law ([controller] law) raised or broke its contract",
    "non_finite": "a state or command became NaN or infinite",
    "output_error": "a file could not be written (a full disk, a file-size limit)",
    "crashed": "the run's process died (SUMO crashed it)",
    "error": "a bug of sumo_platoon (the traceback is printed)",
    "sigint": "Ctrl-C (SIGINT)",
    "sigterm": "SIGTERM",
}

#: The phases of a run, as ``phase`` names them, and how a cause says them.
PHASES = {"prepare": "the preparation (netconvert, the route file)", "insertion": "SUMO's start and insertion",
          "loop": "the loop", "outputs": "the writing of the outputs"}


def _call_hooks(hooks, method: str, *args, passthrough=()) -> None:
    """Call ``method`` of every hook; wrap what they raise (but ``passthrough`` types, e.g. SUMO's errors)."""
    for h in hooks:
        try:
            getattr(h, method)(*args)
        except passthrough:
            raise
        except Exception as exc:
            raise PluginError(h, exc) from exc


def make_controller(kernel: SumoKernel, sc: Scenario, pp: PreparedPlatoon, on_lost, network=None):
    """The controller of one prepared platoon; read-only when one of SUMO's own models drives it."""
    pl, dt = pp.config, sc.simulation.step_length
    if not sc.paper_law:
        spec = SUMO_MODELS[sc.controller.model]
        return sumo_driven_controller(kernel, pp.ids, pp.profile, dt, pp.depart_x, pl.vehicle_length, pp.geometry,
                                      pl, sc.profile, parameters=spec.vehicle_parameters(pl),
                                      cruise_parameter=spec.cruise_parameter, on_lost=on_lost, network=network)
    return paper_controller(kernel, pp.ids, pp.profile, dt, pp.depart_x, pl.vehicle_length, pp.geometry, pl,
                            sc.profile, options=sc.control_options(pl), on_lost=on_lost, network=network)


def theorem_options(sc: Scenario, pp: PreparedPlatoon) -> ControlOptions:
    """The law's settings the theorem's figures are computed for (the paper's law alone for SUMO's models
    and for a user's law: the theorem is about the paper's)."""
    if sc.paper_law and not sc.controller.law:
        return sc.control_options(pp.config)
    return ControlOptions.paper(len(pp.ids))


class TrajectoryLog:
    """Every ``log_every``-th step of the chosen vehicles into the trajectory files.

    Vehicle and edge ids go to the writer as integer codes (into every platoon's
    ids, and into the kernel's list of edges seen): no strings are built per step;
    the lanes come from a :class:`~sumo_platoon.sumo.lanes.LaneTracker` per
    state.  ``groups[k]`` is the number of consecutive platoons the k-th state
    of a step covers (a batch; default one each).  ``deltas`` keeps Lemma 1's
    figures of the rows written (:class:`~sumo_platoon.analysis.theorem.DeltaByVehicle`).
    """

    def __init__(self, out_dir: Path, output: OutputTable, platoons: list, kernel: SumoKernel, groups=None,
                 estimate: bool = False):
        platoon_ids = [pp.ids for pp in platoons]
        sizes = [len(ids) for ids in platoon_ids]
        self.every = int(output.log_every)
        masks = [_log_selection(output, n) for n in sizes]
        self.enabled = any(m is None or m.any() for m in masks)
        # code of a platoon's first member among every platoon's ids, one after another
        offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64) - 1
        # each state the run logs covers ``groups[k]`` consecutive platoons (a batch), numbered one after another
        bounds = np.concatenate(([0], np.cumsum(groups if groups is not None else [1] * len(sizes))))
        self.masks = [_joined(masks[a:b], sizes[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
        self.offsets = offsets[bounds[:-1]]
        self.lanes = [LaneTracker(kernel, [pp.geometry for pp in platoons[a:b]], sizes[a:b],
                                  [pp.config.change_lanes for pp in platoons[a:b]])
                      for a, b in zip(bounds[:-1], bounds[1:])]
        names = [str(i) for ids in platoon_ids for i in ids]
        self.deltas = DeltaByVehicle(names)
        self.writer = TrajectoryWriter(out_dir, parquet=output.parquet, csv=output.csv,
                                       categories={"mode": MODE_NAMES, "estimate": SOURCE_NAMES},
                                       labels={"vehicle": names, "edge": kernel.lane_edges},
                                       extra=["estimate"] if estimate else [], on_chunk=self._chunk)

    def _chunk(self, cols: dict) -> None:
        self.deltas.add(cols["vehicle"], cols["index"], cols["e1"], cols["e2"], cols["mode"], cols["time"])

    def log(self, kernel: SumoKernel, states, step: int) -> None:
        if not (self.enabled and step % self.every == 0):
            return
        for st, mask, offset, lanes in zip(states, self.masks, self.offsets, self.lanes):
            if st is None:
                continue
            if mask is None:
                self.writer.append(log_columns(st, kernel, offset, lanes=lanes))
            else:
                rows = np.flatnonzero(mask[st.position - 1])
                if rows.size:
                    self.writer.append(log_columns(st, kernel, offset, rows, lanes))


def log_columns(state, kernel: SumoKernel, offset: int, rows=None, lanes=None) -> dict:
    """One step of a platoon (or a batch) as trajectory columns, ``vehicle`` and ``edge`` as the writer's codes.

    ``offset`` + position is the vehicle's code; ``rows`` (positions in the
    state's arrays) selects the vehicles to log; ``lanes``, a
    :class:`~sumo_platoon.sumo.lanes.LaneTracker`, finds their lanes (None:
    SUMO is asked for each).  ``mode`` stays an integer code: the writer turns
    it into its label once per chunk.
    """
    fb = state.feedback
    cols = {"vehicle": state.position, "index": state.index, "x": state.x, "speed": state.speed, "accel": fb.accel,
            "mode": fb.mode, "e1": fb.speed_error, "e2": fb.spacing_error, "v_desired": state.v_desired,
            "headway": state.headway, "gap": state.gap}
    ids = state.ids
    if state.estimate is not None:
        cols["estimate"] = state.estimate
    if rows is not None:
        cols = {k: v[rows] for k, v in cols.items()}
        ids = ids[rows]
    ids = ids.tolist()
    codes = kernel.read_lanes(ids) if lanes is None else lanes.codes(cols["vehicle"], ids, cols["x"])
    cols["vehicle"] = cols["vehicle"] + offset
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


class Run:
    """One scenario run.  ``start()``, then ``step()`` while it returns True, then ``finish()``.

    ``hooks`` are :class:`~sumo_platoon.sumo.hooks.RunHook` instances (None:
    :func:`~sumo_platoon.sumo.hooks.default_hooks`).  ``gui`` (True or a
    :class:`~sumo_platoon.sumo.gui.GuiOptions`) runs sumo-gui through traci
    (``backend`` is then ``"traci"``), the members coloured by the law's branch.
    ``batch`` steps consecutive platoons under the paper's law together
    (:class:`~sumo_platoon.sumo.batch.PlatoonBatch`, the same results);
    False steps every controller on its own.
    """

    def __init__(self, sc: Scenario, out_dir: Path, *, progress: bool = True, backend: str = "libsumo",
                 gui=False, hooks=None, final_dir: Path | None = None, batch: bool = True):
        self.scenario = sc
        self.batch = batch
        self.out_dir = Path(out_dir)
        # where the folder goes when the run ends (out_dir is its staging folder)
        self.final_dir = Path(final_dir) if final_dir is not None else self.out_dir
        self.phase = self.ended_in = "prepare"
        self.status, self.reason, self.cause = "running", "", ""
        self.failure: BaseException | None = None
        self.kernel: SumoKernel | None = None
        self.on_phase = self.on_signal = None   # callbacks of a supervising process (sumo.isolate)
        self.gui = GuiOptions() if gui is True else (gui or None)
        self.backend = "traci" if self.gui else backend
        self.colours = None
        self.hooks = default_hooks() if hooks is None else list(hooks)
        # called every step: only the hooks that do something after a step
        self.stepping = [h for h in self.hooks if type(h).after_step is not RunHook.after_step]
        self.bar = Progress("sumo-platoon", progress)
        self.dt = float(sc.simulation.step_length)
        self.end = float(sc.simulation.end)
        self.steps = 0
        self.collisions: list = []
        self.faults: list[dict] = []
        self.departed: set[str] = set()
        self.t_wall = wallclock.perf_counter()
        self.t_loop = self.cpu_loop = 0.0
        self.until = None   # the first platoon collision: {time, reason, vehicles (frames frozen then)}

    # --- start -------------------------------------------------------------------------------
    def start(self) -> None:
        """Prepare, start SUMO, insert the platoons and take them over."""
        sc = self.scenario
        self.p = p = prepare(sc, self.out_dir)
        write_json(p.out_dir / "scenario.json", sc.to_dict())
        write_csv(p.out_dir / "profile.csv", _profile_frame(p.platoons[0].profile))
        self.kernel = kernel = SumoKernel(self.backend)
        cmd = merge_list_options(sumo_command(p, gui=bool(self.gui)) + [a for h in self.hooks for a in h.sumo_args(p)])
        cmd += scenario_arguments(p, cmd)
        if self.gui:
            cmd += self.gui.arguments()
        self.cmd = cmd
        self.controllers = [make_controller(kernel, sc, pp, self._lost, p.network) for pp in p.platoons]
        self.guarantees = [assess(pp.profile, pp.x0, pp.y0, pp.config.time_headway, pp.config.vehicle_length,
                                  theorem_options(sc, pp), self.dt) for pp in p.platoons]
        several = len(p.platoons) > 1
        for g, pp in zip(self.guarantees, p.platoons):
            where = f"platoon '{pp.config.id}': " if several else ""
            for line in g.warnings:
                print(f"warning: {where}{line}", file=sys.stderr)
        # what each step steps: batches of platoons and single controllers, each with its statistics
        self.steppers = steppers(kernel, self.controllers) if self.batch else list(self.controllers)
        self.groups = [s.controllers if isinstance(s, PlatoonBatch) else [s] for s in self.steppers]
        self.stats = [RunningStats(sum(c.ids.size for c in g)) for g in self.groups]
        estimate = any(getattr(c, "predictor", None) is not None for c in self.controllers)
        self.log = TrajectoryLog(p.out_dir, sc.output, p.platoons, kernel, [len(g) for g in self.groups], estimate)
        write_text(p.out_dir / "sumo_command.txt", shlex.join(relocated_command(cmd, p.out_dir, self.final_dir)) + "\n")

    def insert(self) -> None:
        """Start SUMO and insert the platoons at t = dt without moving them; the controllers take over."""
        kernel = self.kernel
        kernel.start(self.cmd)
        self.enter("insertion", "SUMO inserts the platoons")   # its first step: long for a large platoon
        kernel.step()
        self.departed.update(kernel.departed_ids())  # background traffic departing at t = 0 counts too
        present = set(kernel.vehicle_ids())
        missing = [i for pp in self.p.platoons for i in pp.ids if i not in present]
        if missing:
            raise SumoError(f"SUMO did not insert {len(missing)} platoon vehicle(s), first {missing[0]}; see sumo.log")
        for c in self.controllers:
            c.attach()
        if self.gui:
            self.colours = BranchColours(kernel)
        _call_hooks(self.hooks, "on_start", self.p, kernel, passthrough=kernel.errors)
        self.t_loop, self.cpu_loop = wallclock.perf_counter(), wallclock.process_time()

    def _lost(self, lost: list[str], time: float) -> None:
        """A controller's members vanished before their route's end: a fault; the end of the run if so configured."""
        self.faults += [{"time": time, "kind": "vehicle_lost", "vehicle": v,
                         "cause": f"platoon vehicle {v} left the simulation before its route's end"} for v in lost]
        if self.scenario.simulation.on_vehicle_lost == "stop":
            raise VehicleLost(f"platoon vehicle(s) {', '.join(lost)} left the simulation before the route's end "
                              f"at t = {time:.2f} s")

    # --- the loop ----------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """True while SUMO's time has not reached the scenario's end."""
        return self.kernel.time() < self.end - 0.5 * self.dt

    def step(self) -> bool:
        """One step of every platoon and of SUMO; False when the run must stop (empty, a collision that stops it)."""
        kernel = self.kernel
        states = [s.step() for s in self.steppers]   # members, read, compute, apply
        live = [st for st in states if st is not None]
        if not live:
            return False
        for st in live:
            bad = non_finite(st, commanded=self.scenario.paper_law)
            if bad:
                raise NonFiniteState(bad)
        if self.colours is not None:
            self.colours.show(live)
        for st, run_stats in zip(states, self.stats):
            if st is not None:
                run_stats.update(st.position - 1, st.headway, st.feedback.speed_error, st.feedback.accel, st.gap)
        self.log.log(kernel, states, self.steps)
        kernel.step()
        self.steps += 1
        if self.stepping:
            _call_hooks(self.stepping, "after_step", self.p, kernel, self._first_state(states),
                        passthrough=kernel.errors)
        new = kernel.collisions()
        if new:
            self.collisions += new
            self._first_contact(new)
            if self.scenario.simulation.on_collision == "stop":
                self.end_as("failed", "collision", _describe_collision(new[0]))
                return False
        self.departed.update(kernel.departed_ids())
        self.bar.show(live[0].time / self.end if self.end > 0 else 1.0, f"t={live[0].time:7.1f} s")
        return True

    def _first_state(self, states) -> PlatoonState:
        """The state of the first platoon still driving (what a hook's ``after_step`` gets)."""
        for s, st in zip(self.steppers, states):
            if st is not None:
                return s.state_of(0) if isinstance(s, PlatoonBatch) else st

    def _first_contact(self, new) -> None:
        """At the first contact of a platoon vehicle the per-vehicle figures are frozen: after it they mean nothing."""
        if self.until is not None:
            return
        members = {i for pp in self.p.platoons for i in pp.ids}
        mine = [c for c in new if c.collider in members or c.victim in members]
        if mine:
            c = mine[0]
            self.until = {"time": c.time, "reason": f"first collision: {c.collider} hit {c.victim}",
                          "vehicles": platoon_tables(self)}
            self.log.deltas.until = c.time

    def settle(self) -> None:
        """After the last step: members that arrived in it leave (and vanished ones are lost)."""
        time = self.kernel.time()
        for s in self.steppers:
            if len(s.members):
                s.leave(time)

    # --- the phases, as run_scenario drives them ---------------------------------------------
    def enter(self, phase: str, detail: str = "") -> None:
        """Start a phase (``detail``: a step inside it): the staging folder's summary.json says it, and a
        supervising process hears of it.

        A staging folder that a hard kill leaves behind still says how far its run got.
        """
        self.phase = phase
        try:
            write_json(self.out_dir / "summary.json", {"status": "running", "phase": phase, "detail": detail,
                                                       "vehicles": sum(pl.vehicles for pl in self.scenario.platoons),
                                                       "time_reached": 0.0})
        except OutputError:   # a full disk: the run finds out where it matters, and says so
            pass
        if self.on_phase is not None:
            self.on_phase(phase)

    def end_as(self, status: str, reason: str, cause: str) -> None:
        """Record how the run ended; the first ending counts (a later one does not hide it)."""
        if self.status in ("running", "completed"):
            self.status, self.reason, self.cause, self.ended_in = status, reason, cause, self.phase

    def phase_text(self) -> str:
        """The current phase as a cause says it."""
        return PHASES.get(self.phase, self.phase)

    @staticmethod
    def succeeded(summary: dict) -> bool:
        """:func:`run_succeeded` (for the process that runs SUMO)."""
        return run_succeeded(summary)

    def end_fields(self) -> dict:
        """``reason`` and ``phase`` of a run that did not complete (nothing for a completed one)."""
        if self.status in ("completed", "running"):
            return {}
        return {"reason": self.reason, "phase": self.ended_in}

    def begin(self) -> bool:
        """:meth:`start` with SIGINT and SIGTERM raising; False if a signal or a full disk ended the run there.

        A mistake in the scenario (:class:`~sumo_platoon.scenario.ScenarioError`) is raised.
        """
        try:
            with signals_raise(self.on_signal):
                self.enter("prepare")
                self.start()
            return True
        except KeyboardInterrupt as exc:
            stop = as_interrupted(exc)
            self.end_as("interrupted", stop.reason, f"{stop.describe()} during {PHASES['prepare']}")
        except OutputError as exc:
            self.end_as("failed", "output_error", str(exc))
        with SignalNote():
            self.summary = self.ending_summary()
            write_json(self.out_dir / "summary.json", self.summary)
        return False

    def execute(self) -> None:
        """Insertion and the loop; how the run ended goes to status, reason and cause.

        A SIGINT or SIGTERM is noted at once (a supervising process hears of
        it) and acted on between two steps, so that no exchange with SUMO is
        cut in half (over traci that would leave the socket out of step).
        """
        note = SignalNote(self.on_signal)
        try:
            with note, messages_to_log_only():   # SUMO's warnings go to sumo.log, counted
                self.enter("insertion")
                self.insert()
                _raise_noted(note)
                self.enter("loop")
                while self.running:
                    _raise_noted(note)
                    if not self.step():
                        break
                else:
                    self.settle()
                _raise_noted(note)
        except BaseException as exc:   # every way a run can end is recorded; a bug is raised after the outputs
            self.record_exception(exc)
        if self.status == "running":
            self.status = "completed"

    def record_exception(self, exc: BaseException) -> None:
        """The status, reason and cause an exception of the insertion or the loop stands for."""
        t = _time_or_nan(self.kernel)
        sumo_errors = self.kernel.errors if self.kernel is not None else ()
        if isinstance(exc, KeyboardInterrupt):
            stop = as_interrupted(exc)
            self.end_as("interrupted", stop.reason, f"{stop.describe()} at t = {t:.2f} s, during {PHASES[self.phase]}")
        elif isinstance(exc, PluginError):
            self.end_as("failed", "plugin_error", f"at t = {t:.2f} s in {exc}")
            write_text(self.out_dir / "plugin_error.txt", "".join(traceback.format_exception(exc.exc)))
        elif isinstance(exc, LawError):   # a user's law ([controller] law) raised or broke its contract
            self.end_as("failed", "plugin_error", f"at t = {t:.2f} s: {exc}")
            write_text(self.out_dir / "plugin_error.txt", f"at t = {t:.2f} s: {exc}\n\n{exc.report}")
        elif sumo_errors and isinstance(exc, sumo_errors):
            self.end_as("failed", "sumo_error", f"SUMO error at t = {t:.2f} s: {exc}" + self.sumo_reasons(exc))
        elif isinstance(exc, VehicleLost):
            self.end_as("failed", "vehicle_lost", str(exc))
        elif isinstance(exc, NonFiniteState):
            self.end_as("failed", "non_finite", str(exc))
        elif isinstance(exc, OutputError):
            self.end_as("failed", "output_error", f"{exc} (at t = {t:.2f} s)")
        elif isinstance(exc, SumoError):
            self.end_as("failed", "sumo_error", str(exc) + self.sumo_reasons(exc))
        else:   # a bug: still leave a readable run folder, then raise it
            self.end_as("failed", "error", f"{type(exc).__name__}: {exc}")
            self.failure = exc

    def sumo_reasons(self, exc) -> str:
        """SUMO's own error lines from sumo.log, where the message does not have them already."""
        lines = [ln for ln in sumo_log_errors(self.out_dir) if ln not in str(exc)]
        return (" (sumo.log: " + " / ".join(lines) + ")") if lines else ""

    def conclude(self, note: SignalNote) -> dict:
        """The outputs phase (inside ``note``: signals are noted, not raised): close, write the summary."""
        self.enter("outputs")
        try:
            self.close()
        except OutputError as exc:
            self.end_as("failed", "output_error", str(exc))
        short = [] if self.keeps_window else cut_short_outputs(self.out_dir)   # a kept window: SUMO writes on
        if short:   # SUMO does not say when a write fails (a full disk): files that do not end are not kept
            for name in short:
                (self.out_dir / name).unlink()
            what = (f"SUMO's output {', '.join(short)} ended before its last line (a full disk or a file-size "
                    "limit) and is not kept")
            if self.reason == "output_error":
                self.cause += f"; {what}"
            self.end_as("failed", "output_error", what)
        return self.finish(self.status, self.cause, note)

    def ending_summary(self) -> dict:
        """The summary of a run that ended without its figures (in the preparation, or its process died)."""
        if not (self.out_dir / "scenario.json").exists():
            write_json(self.out_dir / "scenario.json", self.scenario.to_dict())
        return {"status": self.status, "cause": self.cause, **self.end_fields(),
                "vehicles": sum(pl.vehicles for pl in self.scenario.platoons), "steps": self.steps,
                "time_reached": getattr(self, "time_reached", None), "package_version": __version__}

    # --- finish ------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the clocks, close the trajectory files and SUMO (SUMO is closed even if the files fail)."""
        self.t_loop = wallclock.perf_counter() - self.t_loop if self.t_loop else 0.0
        self.cpu_loop = wallclock.process_time() - self.cpu_loop if self.cpu_loop else 0.0
        self.time_reached = _time_or_nan(self.kernel)
        self.bar.close()
        try:
            self.log.writer.close()
        finally:
            self.sumo_version = self.kernel.version()
            if not self.keeps_window:   # a kept window stays connected (no dialog) until the user closes it
                self.kernel.close()

    @property
    def keeps_window(self) -> bool:
        """True when sumo-gui's window stays open after the run (``--gui-keep``)."""
        return bool(self.gui and self.gui.keep)

    def wait_for_window(self) -> None:
        """The run folder is in place: wait until the user closes sumo-gui's window, then disconnect.

        SUMO ends its own outputs then (their files were moved with the folder, still open).
        """
        print(f"run folder: {self.final_dir} written; sumo-gui stays open: close its window to end the command",
              file=sys.stderr)
        with SignalNote(lambda signum: self._end_window()):   # SIGINT/SIGTERM: SUMO ends its outputs, then goes
            if self.kernel.process is not None:
                self.kernel.process.wait()
        self.kernel.close()

    def _end_window(self) -> None:
        """A signal while the window is kept: the connection, then the window goes (sumo-gui ends its own
        outputs only when its user closes it)."""
        self.kernel.close(wait=False)   # the window itself would stay (--quit-on-end false)
        if self.kernel.process is not None and self.kernel.process.poll() is None:
            self.kernel.process.terminate()

    def finish(self, status: str, cause: str, note: SignalNote | None = None) -> dict:
        """Write vehicles.csv, the limit changes and summary.json; return the summary.

        With a signal noted in ``note`` the hooks' after-run work (the
        detectors' check) is left out and the run counts as interrupted.
        """
        noted = note.interrupted if note is not None else None
        try:
            summary = build_summary(self, status, cause)
        except OutputError as exc:
            self.end_as("failed", "output_error", str(exc))
            summary = self.ending_summary()
        else:
            if self.keeps_window:   # SUMO ends its outputs when the window closes: nothing to read yet
                summary["after_run"] = ("left out: sumo-gui stays open and SUMO ends its outputs when its window "
                                        "closes; then sumo-platoon validate DIR checks the detectors")
            try:
                if noted is None and self.reason != "output_error" and not self.keeps_window:   # readable files
                    _call_hooks(self.hooks, "after_run", self.p, summary, passthrough=(OutputError, DetectorOutputError))
            except PluginError as exc:
                self.end_as("failed", "plugin_error", f"after the run in {exc}")
            except (OutputError, DetectorOutputError) as exc:
                self.end_as("failed", "output_error", str(exc))
        if noted is not None:
            self.end_as("interrupted", noted.reason, f"{noted.describe()} during {PHASES['outputs']}")
        summary.update({"status": self.status, "cause": self.cause, **self.end_fields()})
        summary["wall_seconds"] = wallclock.perf_counter() - self.t_wall
        write_json(self.out_dir / "summary.json", summary)
        return summary


def run_scenario(sc: Scenario, out_dir: Path, progress: bool = True, backend: str = "libsumo",
                 gui=False, hooks=None, *, force: bool = False, isolate: bool = False) -> dict:
    """Run a checked scenario; write the run folder; return the summary dict.

    ``gui`` (True or a :class:`~sumo_platoon.sumo.gui.GuiOptions`) runs sumo-gui through traci;
    with ``keep`` the call returns once the window is closed.  ``hooks`` are
    :class:`~sumo_platoon.sumo.hooks.RunHook` instances (None: the default
    hooks, SUMO's detectors and the steady-state check); an exception in one
    stops the run cleanly with status ``failed``, reason ``plugin_error``.

    The run is a transaction on ``out_dir``
    (:class:`~sumo_platoon.io.transaction.FolderTransaction`): it is written
    in a staging folder beside it and moved into place when it ends, with a
    ``summary.json`` whose ``status`` is completed, failed or interrupted.
    An existing run folder is replaced only with ``force``; a mistake in the
    scenario raises :class:`~sumo_platoon.scenario.ScenarioError` and leaves
    ``out_dir`` as it was; a folder that cannot be written raises
    :class:`~sumo_platoon.io.transaction.RunFolderError`.  ``isolate`` runs
    SUMO in a forked process that this one supervises
    (:mod:`sumo_platoon.sumo.isolate`: signals act in every phase; the
    hooks' objects then run in that process).
    """
    folder = FolderTransaction(out_dir, force=force)
    staging = folder.begin()
    try:
        run = Run(sc, staging, progress=progress, backend=backend, gui=gui, hooks=hooks, final_dir=folder.target)
        if not run.begin():
            summary = run.summary
        elif isolate:
            summary = run_isolated(run, on_written=lambda: _move_into_place(folder, run))
        else:
            run.execute()
            with SignalNote() as note:
                summary = run.conclude(note)
        with SignalNote():
            folder.commit()
        if run.keeps_window and not isolate:
            run.wait_for_window()
    finally:
        folder.release()
    if run.failure is not None:
        raise run.failure
    return summary


def _move_into_place(folder: FolderTransaction, run: Run) -> None:
    """Commit a run whose process still waits (for a kept sumo-gui window); this process reads it there."""
    with SignalNote():
        folder.commit()
    run.out_dir = folder.target


def run_succeeded(summary: dict) -> bool:
    """A run succeeded if it completed with no platoon collision and no fault."""
    return (summary.get("status") == "completed" and not summary.get("platoon_collisions", summary.get("collisions"))
            and not summary.get("faults"))


def _time_or_nan(kernel: SumoKernel) -> float:
    try:
        return kernel.time()
    except Exception:
        return float("nan")


def _raise_noted(note: SignalNote) -> None:
    """Raise the signal a note holds, as :class:`~sumo_platoon.io.interrupts.Interrupted`."""
    if note.first is not None:
        raise note.interrupted


def non_finite(state, commanded: bool) -> str | None:
    """What is not finite in one platoon step, naming the first vehicle and the time (None: all finite).

    Positions and speeds always; the law's acceleration and the commanded
    speed when the controller commands them (``commanded``).  One sum screens
    the whole step: only a step whose sum is not finite is searched.
    """
    arrays = {"x": state.x, "speed": state.speed}
    if commanded:
        arrays |= {"acceleration": state.feedback.accel, "commanded speed": state.command_speed}
    with np.errstate(over="ignore", invalid="ignore"):
        if math.isfinite(sum(float(a.sum()) for a in arrays.values())):
            return None
    for name, a in arrays.items():
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            j = bad[0]
            return (f"the {name} of vehicle {state.ids[j]} is {a[j]} at t = {state.time:.2f} s "
                    f"({bad.size} vehicle(s) in all): the law's numbers overflowed; lower the gains "
                    "or the perturbation")
    return None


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


def _describe_collision(c) -> str:
    return f"collision at t = {c.time:.2f} s: {c.collider} hit {c.victim} on lane {c.lane} at {c.pos:.2f} m"


def _profile_frame(profile) -> dict:
    return {"x": profile.knots_x, "v_desired": profile.knots_v}

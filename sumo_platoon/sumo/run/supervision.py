"""A supervised run: its phases, the signals it answers, and how it ended.

:class:`Run` goes through four phases (:data:`PHASES`): ``prepare`` (:meth:`Run.start`: network, profiles,
route file, the fleet, the theorem's figures), ``insertion`` and ``loop`` (:meth:`Run.execute`, which drives
the :class:`~sumo_platoon.sumo.run.loop.Loop`), and ``outputs`` (:meth:`Run.conclude`: the files closed, the
summary written).  Every way a run can end becomes a ``status`` of ``completed``, ``failed`` or
``interrupted`` with a ``reason`` (:data:`REASONS`), a ``cause`` and the ``phase`` it ended in.
:func:`run_scenario` drives the phases inside a transaction on the run folder
(:mod:`sumo_platoon.io.transaction`: a lock, a staging folder, one move into place).
"""
from __future__ import annotations

import shlex
import sys
import time as wallclock
import traceback
from pathlib import Path

from ... import __version__
from ...control.user_law import LawError
from ...io.files import OutputError, write_csv, write_json, write_text
from ...io.summary import Summary, write_summary
from ...io.interrupts import SignalNote, as_interrupted, signals_raise
from ...io.progress import Progress
from ...io.transaction import FolderTransaction
from ...scenario import Scenario
from ..prepare.command import merge_list_options, relocated_command, sumo_command
from ..readouts.detectors import DetectorOutputError
from ..process.isolate import run_isolated
from ..kernel import SumoError, SumoKernel, messages_to_log_only
from ..prepare.inputs import guarantees, prepare
from ..prepare.sumocfg import scenario_arguments
from ..step.fleet import Fleet
from .fleet import make_fleet
from .gui import GuiOptions, wait_for_window
from .hooks import default_hooks
from .scripted import scenario_hooks
from .loop import Loop, NonFiniteState, PluginError, VehicleLost, call_hooks, time_or_nan
from .outputs import TrajectoryLog, cut_short_outputs, profile_frame, sumo_log_errors
from .summary import build_summary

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


class _Ending:
    """How a :class:`Run` goes through its phases and ends: the phase it is in, and its status, reason and cause
    (the first ending counts).  ``Run.__init__`` sets the attributes."""

    def enter(self, phase: str, detail: str = "") -> None:
        """Start a phase (``detail``: a step inside it): the staging folder's summary.json says it, and a
        supervising process hears of it.

        A staging folder that a hard kill leaves behind still says how far its run got.
        """
        self.phase = phase
        try:
            write_summary(self.out_dir / "summary.json",
                          Summary(status="running", phase=phase, detail=detail,
                                  vehicles=sum(pl.vehicles for pl in self.scenario.platoons), time_reached=0.0))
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
    def succeeded(summary: Summary) -> bool:
        """:func:`run_succeeded` (for the process that runs SUMO)."""
        return run_succeeded(summary)

    def end_fields(self) -> dict:
        """``reason`` and ``phase`` of a run that did not complete (nothing for a completed one)."""
        if self.status in ("completed", "running"):
            return {}
        return {"reason": self.reason, "phase": self.ended_in}

    def record_exception(self, exc: BaseException) -> None:
        """The status, reason and cause an exception of the insertion or the loop stands for."""
        t = time_or_nan(self.kernel)
        sumo_errors = self.kernel.errors if self.kernel is not None else ()
        status, reason, cause = exception_ending(exc, t, sumo_errors, self.out_dir, PHASES[self.phase])
        self.end_as(status, reason, cause)
        if reason == "error":   # a bug: still leave a readable run folder, then raise it
            self.failure = exc

    def sumo_reasons(self, exc) -> str:
        """SUMO's own error lines from this run's sumo.log, where ``exc``'s message does not have them."""
        return sumo_reasons(self.out_dir, exc)

    def ending_summary(self, steps: int | None = -1) -> Summary:
        """The summary of a run that ended without its figures (in the preparation, or its process died;
        ``steps`` None: how far it got is not known here)."""
        if not (self.out_dir / "scenario.json").exists():
            write_json(self.out_dir / "scenario.json", self.scenario.to_dict())
        loop = self.loop
        if steps == -1:
            steps = loop.steps if loop is not None else 0
        return Summary(status=self.status, cause=self.cause, **self.end_fields(),
                       vehicles=sum(pl.vehicles for pl in self.scenario.platoons), steps=steps,
                       time_reached=loop.time_reached if loop is not None else None, package_version=__version__)


class Run(_Ending):
    """One scenario run.  ``begin()`` (prepare), then ``execute()`` (insertion and loop), then ``conclude()``.

    ``hooks`` are :class:`~sumo_platoon.sumo.run.hooks.RunHook` instances (None:
    :func:`~sumo_platoon.sumo.run.hooks.default_hooks`).  ``gui`` (True or a
    :class:`~sumo_platoon.sumo.run.gui.GuiOptions`) runs sumo-gui through traci (``backend`` is then
    ``"traci"``), the members coloured by the law's branch.
    """

    def __init__(self, sc: Scenario, out_dir: Path, *, progress: bool = True, backend: str = "libsumo",
                 gui=False, hooks=None, final_dir: Path | None = None, merge: bool = True):
        self.scenario = sc
        self.merge = merge   # the fleet's passes (see Fleet): False only to check that merging changes nothing
        self.out_dir = Path(out_dir)
        # where the folder goes when the run ends (out_dir is its staging folder)
        self.final_dir = Path(final_dir) if final_dir is not None else self.out_dir
        self.phase = self.ended_in = "prepare"
        self.status, self.reason, self.cause = "running", "", ""
        self.failure: BaseException | None = None
        self.on_phase = self.on_signal = None   # callbacks of a supervising process (sumo.process.isolate)
        self.gui = GuiOptions() if gui is True else (gui or None)
        self.backend = "traci" if self.gui else backend
        self.hooks = scenario_hooks(sc) + (default_hooks() if hooks is None else list(hooks))
        self.bar = Progress("sumo-platoon", progress)
        self.t_wall = wallclock.perf_counter()
        self.faults: list[dict] = []
        self.p = None                    # the prepared scenario
        self.kernel: SumoKernel | None = None
        self.cmd: list[str] = []
        self.fleet: Fleet | None = None
        self.guarantees: list = []       # the theorem's figures, per platoon
        self.log: TrajectoryLog | None = None
        self.loop: Loop | None = None
        self.sumo_version = "unknown"
        self.summary: Summary | None = None

    # --- prepare -----------------------------------------------------------------------------------
    def start(self) -> None:
        """Prepare, write what the run uses, build SUMO's command line, the fleet and the theorem's figures."""
        sc = self.scenario
        self.p = p = prepare(sc, self.out_dir)
        write_json(p.out_dir / "scenario.json", sc.to_dict())
        write_csv(p.out_dir / "profile.csv", profile_frame(p.reference.profile))
        self.kernel = kernel = SumoKernel(self.backend)
        cmd = merge_list_options(sumo_command(p, gui=bool(self.gui)) + [a for h in self.hooks for a in h.sumo_args(p)])
        cmd += scenario_arguments(p, cmd)
        if self.gui:
            cmd += self.gui.arguments()
        self.cmd = cmd
        self.fleet = make_fleet(kernel, sc, p, self._lost, self.merge)
        self.guarantees = [guarantees(sc, pp) for pp in (p.platoons or [p.reference])]
        several = len(p.platoons) > 1
        for g, pp in zip(self.guarantees if p.platoons else [], p.platoons):
            where = f"platoon '{pp.config.id}': " if several else ""
            for line in g.warnings:
                print(f"warning: {where}{line}", file=sys.stderr)
        estimate = self.fleet.predicts
        self.log = TrajectoryLog(p.out_dir, sc.output, p.platoons, kernel, estimate, names=self.fleet.names,
                                 traffic=sc.automation is not None and sc.automation.log)
        self.loop = Loop(p, kernel, self.fleet, self.log, self.hooks, bool(self.gui), self.bar)
        write_text(p.out_dir / "sumo_command.txt", shlex.join(relocated_command(cmd, p.out_dir, self.final_dir)) + "\n")

    def _lost(self, lost: list[str], time: float) -> None:
        """Members vanished before their route's end: a fault; the end of the run if so configured."""
        self.faults += [{"time": time, "kind": "vehicle_lost", "vehicle": v,
                         "cause": f"platoon vehicle {v} left the simulation before its route's end"} for v in lost]
        if self.scenario.simulation.on_vehicle_lost == "stop":
            raise VehicleLost(f"platoon vehicle(s) {', '.join(lost)} left the simulation before the route's end "
                              f"at t = {time:.2f} s")

    # --- the phases, as run_scenario drives them -------------------------------------------------------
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
            write_summary(self.out_dir / "summary.json", self.summary)
        return False

    def execute(self) -> None:
        """Insertion and the loop; how the run ended goes to status, reason and cause.

        A SIGINT or SIGTERM is noted at once (a supervising process hears of
        it) and acted on between two steps, so that no exchange with SUMO is
        cut in half (over traci that would leave the socket out of step).
        """
        note = SignalNote(self.on_signal)
        loop = self.loop
        try:
            with note, messages_to_log_only():   # SUMO's warnings go to sumo.log, counted
                self.enter("insertion")
                loop.insert(self.cmd, lambda *where: (_raise_noted(note), self.enter(*where)))   # SUMO started:
                # a signal that came while it loaded is acted on before its first step, which may be long
                _raise_noted(note)
                self.enter("loop")
                while loop.running:
                    _raise_noted(note)
                    if not loop.step():
                        if loop.collision_stop is not None:
                            self.end_as("failed", "collision", _describe_collision(loop.collision_stop))
                        break
                else:
                    loop.settle()
                _raise_noted(note)
        except BaseException as exc:   # every way a run can end is recorded; a bug is raised after the outputs
            self.record_exception(exc)
        if self.status == "running":
            self.status = "completed"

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

    # --- the outputs -------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the clocks, close the trajectory files and SUMO (SUMO is closed even if the files fail)."""
        self.loop.stop_clocks()
        self.bar.close()
        try:
            self.log.close()
        finally:
            self.sumo_version = self.kernel.version()
            if not self.keeps_window:   # a kept window stays connected (no dialog) until the user closes it
                self.kernel.close()

    @property
    def keeps_window(self) -> bool:
        """True when sumo-gui's window stays open after the run (``--gui-keep``)."""
        return bool(self.gui and self.gui.keep)

    def wait_for_window(self) -> None:
        """The run folder is in place: wait until the user closes sumo-gui's window, then disconnect."""
        wait_for_window(self.kernel, self.final_dir)

    def finish(self, status: str, cause: str, note: SignalNote | None = None) -> Summary:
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
                summary.after_run = ("left out: sumo-gui stays open and SUMO ends its outputs when its window "
                                        "closes; then sumo-platoon validate DIR checks the detectors")
            try:
                if noted is None and self.reason != "output_error" and not self.keeps_window:   # readable files
                    call_hooks(self.hooks, "after_run", self.p, summary, passthrough=(OutputError, DetectorOutputError))
            except PluginError as exc:
                self.end_as("failed", "plugin_error", f"after the run in {exc}")
            except (OutputError, DetectorOutputError) as exc:
                self.end_as("failed", "output_error", str(exc))
        if noted is not None:
            self.end_as("interrupted", noted.reason, f"{noted.describe()} during {PHASES['outputs']}")
        summary.update({"status": self.status, "cause": self.cause, **self.end_fields()})
        summary.wall_seconds = wallclock.perf_counter() - self.t_wall
        write_summary(self.out_dir / "summary.json", summary)
        return summary


def run_scenario(sc: Scenario, out_dir: Path, progress: bool = True, backend: str = "libsumo",
                 gui=False, hooks=None, *, force: bool = False, isolate: bool = False) -> Summary:
    """Run a checked scenario; write the run folder; return its :class:`~sumo_platoon.io.summary.Summary`.

    ``gui`` (True or a :class:`~sumo_platoon.sumo.run.gui.GuiOptions`) runs sumo-gui through traci;
    with ``keep`` the call returns once the window is closed.  ``hooks`` are
    :class:`~sumo_platoon.sumo.run.hooks.RunHook` instances (None: the default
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
    (:mod:`sumo_platoon.sumo.process.isolate`: signals act in every phase; the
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


def exception_ending(exc: BaseException, t: float, sumo_errors, out_dir: Path, phase: str) -> tuple[str, str, str]:
    """(status, reason, cause) an exception of the insertion or the loop stands for, at SUMO time ``t`` [s] during
    ``phase`` (its words); a plugin's or a user's law's error is written to ``plugin_error.txt``; reason
    ``error`` is a bug."""
    if isinstance(exc, KeyboardInterrupt):
        stop = as_interrupted(exc)
        return "interrupted", stop.reason, f"{stop.describe()} at t = {t:.2f} s, during {phase}"
    if isinstance(exc, PluginError):
        write_text(out_dir / "plugin_error.txt", "".join(traceback.format_exception(exc.exc)))
        return "failed", "plugin_error", f"at t = {t:.2f} s in {exc}"
    if isinstance(exc, LawError):   # a user's law ([controller] law) raised or broke its contract
        write_text(out_dir / "plugin_error.txt", f"at t = {t:.2f} s: {exc}\n\n{exc.report}")
        return "failed", "plugin_error", f"at t = {t:.2f} s: {exc}"
    if sumo_errors and isinstance(exc, sumo_errors):
        return "failed", "sumo_error", f"SUMO error at t = {t:.2f} s: {exc}" + sumo_reasons(out_dir, exc)
    for kind, reason in ((VehicleLost, "vehicle_lost"), (NonFiniteState, "non_finite")):
        if isinstance(exc, kind):
            return "failed", reason, str(exc)
    if isinstance(exc, OutputError):
        return "failed", "output_error", f"{exc} (at t = {t:.2f} s)"
    if isinstance(exc, SumoError):
        return "failed", "sumo_error", str(exc) + sumo_reasons(out_dir, exc)
    return "failed", "error", f"{type(exc).__name__}: {exc}"


def sumo_reasons(out_dir: Path, exc) -> str:
    """SUMO's own error lines from sumo.log, where the message does not have them already."""
    lines = [ln for ln in sumo_log_errors(out_dir) if ln not in str(exc)]
    return (" (sumo.log: " + " / ".join(lines) + ")") if lines else ""


def run_succeeded(summary: Summary) -> bool:
    """A run succeeded if it completed with no platoon collision and no fault."""
    return summary.status == "completed" and not summary.platoon_collisions and not summary.faults


def _raise_noted(note: SignalNote) -> None:
    """Raise the signal a note holds, as :class:`~sumo_platoon.io.interrupts.Interrupted`."""
    if note.first is not None:
        raise note.interrupted


def _describe_collision(c) -> str:
    return f"collision at t = {c.time:.2f} s: {c.collider} hit {c.victim} on lane {c.lane} at {c.pos:.2f} m"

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
(:func:`build_summary`).  :func:`run_scenario` drives the three and turns
every way a run can end (completed, a collision that stops it, a SUMO error,
Ctrl-C, SIGTERM, a hook's exception) into a status in ``summary.json``.
"""
from __future__ import annotations

import shlex
import sys
import time as wallclock
import traceback
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.metrics import RunningStats
from ..analysis.theorem import DELTA_COLUMNS, delta_by_vehicle, observed
from ..control.delay import SOURCE_NAMES
from ..control.law import MODE_NAMES
from ..control.options import ControlOptions
from ..control.user_law import LawError
from ..control.theorem import assess
from ..io.files import write_csv, write_json, write_text
from ..io.progress import Progress
from ..io.trajectories import TrajectoryWriter, iter_trajectory_columns
from ..scenario import OutputTable, Scenario
from .command import merge_list_options, portable_command, sumo_command
from .controller import paper_controller, sumo_driven_controller
from .gui import BranchColours, GuiOptions
from .hooks import RunHook, default_hooks
from .kernel import SumoError, SumoKernel, count_warnings, messages_to_log_only
from .models import SUMO_MODELS
from .prepare import Prepared, PreparedPlatoon, prepare
from .sumocfg import scenario_arguments


class VehicleLost(SumoError):
    """A platoon vehicle vanished from SUMO and ``on_vehicle_lost = "stop"``."""


class PluginError(Exception):
    """An exception raised by a run hook (user plugin code) during a run."""

    def __init__(self, hook, exc: BaseException):
        self.hook, self.exc = hook, exc
        super().__init__(f"{type(hook).__name__}: {type(exc).__name__}: {exc}")


class _Terminated(Exception):
    """SIGTERM received during a run (a cluster or a sweep cancelling it)."""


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
    """Every ``log_every``-th step of the chosen vehicles into the trajectory files."""

    def __init__(self, out_dir: Path, output: OutputTable, sizes: list[int], estimate: bool = False):
        self.every = int(output.log_every)
        self.masks = [_log_selection(output, n) for n in sizes]
        self.enabled = any(m is None or m.any() for m in self.masks)
        self.writer = TrajectoryWriter(out_dir, parquet=output.parquet, csv=output.csv,
                                       categories={"mode": MODE_NAMES, "estimate": SOURCE_NAMES},
                                       extra=["estimate"] if estimate else [])

    def log(self, kernel: SumoKernel, states, step: int) -> None:
        if not (self.enabled and step % self.every == 0):
            return
        for st, mask in zip(states, self.masks):
            if st is None:
                continue
            if mask is None:
                edges, lanes = kernel.read_location(st.ids)
                self.writer.append(log_columns(st) | {"edge": edges, "lane": lanes})
            else:
                rows = np.flatnonzero(mask[st.index - 1])
                if rows.size:
                    edges, lanes = kernel.read_location(st.ids[rows])
                    self.writer.append(log_columns(st, rows) | {"edge": edges, "lane": lanes})


def log_columns(state, rows=None) -> dict:
    """One step of a platoon as ``trajectories.csv`` columns (edge/lane filled by the caller).

    ``rows`` (positions in the state's arrays) selects the vehicles to log.
    ``mode`` stays an integer code: the writer turns it into its label once
    per chunk rather than once per step.
    """
    fb = state.feedback
    cols = {"vehicle": state.ids, "index": state.index, "x": state.x, "speed": state.speed, "accel": fb.accel,
            "mode": fb.mode, "e1": fb.speed_error, "e2": fb.spacing_error, "v_desired": state.v_desired,
            "headway": state.headway, "gap": state.gap}
    if state.estimate is not None:
        cols["estimate"] = state.estimate
    if rows is not None:
        cols = {k: v[rows] for k, v in cols.items()}
    return {"time": np.full(cols["index"].size, state.time)} | cols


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
    """

    def __init__(self, sc: Scenario, out_dir: Path, *, progress: bool = True, backend: str = "libsumo",
                 gui=False, hooks=None):
        self.scenario = sc
        self.out_dir = Path(out_dir)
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
        self.stats = [RunningStats(len(pp.ids)) for pp in p.platoons]
        estimate = any(getattr(c, "predictor", None) is not None for c in self.controllers)
        self.log = TrajectoryLog(p.out_dir, sc.output, [len(pp.ids) for pp in p.platoons], estimate)
        # a run folder that a hard kill leaves behind still says what happened
        write_json(p.out_dir / "summary.json", {"status": "running", "vehicles": sum(len(pp.ids) for pp in p.platoons),
                                                "time_reached": 0.0})
        write_text(p.out_dir / "sumo_command.txt", shlex.join(cmd) + "\n")

    def insert(self) -> None:
        """Start SUMO and insert the platoons at t = dt without moving them; the controllers take over."""
        kernel = self.kernel
        kernel.start(self.cmd)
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
        states = [c.step() for c in self.controllers]   # members, read, compute, apply
        live = [st for st in states if st is not None]
        if not live:
            return False
        if self.colours is not None:
            self.colours.show(live)
        for st, run_stats in zip(states, self.stats):
            if st is not None:
                run_stats.update(st.index - 1, st.headway, st.feedback.speed_error, st.feedback.accel, st.gap)
        self.log.log(kernel, states, self.steps)
        kernel.step()
        self.steps += 1
        if self.stepping:
            _call_hooks(self.stepping, "after_step", self.p, kernel, live[0], passthrough=kernel.errors)
        new = kernel.collisions()
        if new:
            self.collisions += new
            self._first_contact(new)
            if self.scenario.simulation.on_collision == "stop":
                self.status, self.cause = "collision", _describe_collision(new[0])
                return False
        self.departed.update(kernel.departed_ids())
        self.bar.show(live[0].time / self.end if self.end > 0 else 1.0, f"t={live[0].time:7.1f} s")
        return True

    def _first_contact(self, new) -> None:
        """At the first contact of a platoon vehicle the per-vehicle figures are frozen: after it they mean nothing."""
        if self.until is not None:
            return
        members = {i for pp in self.p.platoons for i in pp.ids}
        mine = [c for c in new if c.collider in members or c.victim in members]
        if mine:
            c = mine[0]
            self.until = {"time": c.time, "reason": f"first collision: {c.collider} hit {c.victim}",
                          "vehicles": [st.frame(pp.ids) for st, pp in zip(self.stats, self.p.platoons)]}

    def settle(self) -> None:
        """After the last step: members that arrived in it leave (and vanished ones are lost)."""
        time = self.kernel.time()
        for c in self.controllers:
            if len(c.members):
                c.leave(time)

    # --- finish ------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the clocks, close the trajectory files and SUMO."""
        self.t_loop = wallclock.perf_counter() - self.t_loop if self.t_loop else 0.0
        self.cpu_loop = wallclock.process_time() - self.cpu_loop if self.cpu_loop else 0.0
        self.time_reached = _time_or_nan(self.kernel)
        self.bar.close()
        self.log.writer.close()
        self.sumo_version = self.kernel.version()
        if not self.keeps_window:   # a kept window stays connected (no dialog) until the user closes it
            self.kernel.close()

    @property
    def keeps_window(self) -> bool:
        """True when sumo-gui's window stays open after the run (``--gui-keep``)."""
        return bool(self.gui and self.gui.keep)

    def wait_for_window(self) -> None:
        """The run folder is written: wait until the user closes sumo-gui's window, then disconnect."""
        print(f"run folder: {self.out_dir} written; sumo-gui stays open: close its window to end the command",
              file=sys.stderr)
        if self.kernel.process is not None:
            self.kernel.process.wait()
        self.kernel.close()

    def finish(self, status: str, cause: str) -> dict:
        """Write vehicles.csv, the limit changes and summary.json; return the summary."""
        summary = build_summary(self, status, cause)
        try:
            _call_hooks(self.hooks, "after_run", self.p, summary)
        except PluginError as exc:
            summary["status"], summary["cause"] = "plugin_error", f"after the run in {exc}"
        summary["wall_seconds"] = wallclock.perf_counter() - self.t_wall
        write_json(self.out_dir / "summary.json", summary)
        return summary


def run_scenario(sc: Scenario, out_dir: Path, progress: bool = True, backend: str = "libsumo",
                 gui=False, hooks=None) -> dict:
    """Run a checked scenario; write the run folder; return the summary dict.

    ``gui`` (True or a :class:`~sumo_platoon.sumo.gui.GuiOptions`) runs sumo-gui through traci;
    with ``keep`` the call returns once the window is closed.  ``hooks`` are
    :class:`~sumo_platoon.sumo.hooks.RunHook` instances (None: the default
    hooks, SUMO's detectors and the steady-state check); an exception in one
    stops the run cleanly with status ``plugin_error``.  A mistake in the
    scenario raises :class:`~sumo_platoon.scenario.ScenarioError` before SUMO starts.
    """
    run = Run(sc, out_dir, progress=progress, backend=backend, gui=gui, hooks=hooks)
    run.start()
    run.status, run.cause = "completed", ""
    failure = None
    old_term = _install_sigterm()
    try:
        with messages_to_log_only():   # SUMO's warnings (one per collision...) go to sumo.log, counted
            run.insert()
            while run.running:
                if not run.step():
                    break
            else:
                run.settle()
    except KeyboardInterrupt:
        run.status, run.cause = "interrupted", "interrupted by the user (Ctrl-C)"
    except _Terminated:
        run.status, run.cause = "interrupted", "terminated (SIGTERM)"
    except PluginError as exc:
        run.status, run.cause = "plugin_error", f"at t = {_time_or_nan(run.kernel):.2f} s in {exc}"
        (run.out_dir / "plugin_error.txt").write_text("".join(traceback.format_exception(exc.exc)))
    except LawError as exc:
        run.status, run.cause = "plugin_error", f"at t = {_time_or_nan(run.kernel):.2f} s: {exc}"
    except run.kernel.errors as exc:
        run.status, run.cause = "sumo_error", f"SUMO error at t = {_time_or_nan(run.kernel):.2f} s: {exc}"
    except VehicleLost as exc:
        run.status, run.cause = "vehicle_lost", str(exc)
    except SumoError as exc:
        run.status, run.cause = "sumo_error", str(exc)
    except Exception as exc:  # a bug: still leave a readable run folder, then re-raise
        run.status, run.cause, failure = "error", f"{type(exc).__name__}: {exc}", exc
    finally:
        run.close()
        _restore_sigterm(old_term)
    summary = run.finish(run.status, run.cause)
    if run.keeps_window:
        run.wait_for_window()
    if failure is not None:
        raise failure
    return summary


def run_succeeded(summary: dict) -> bool:
    """A run succeeded if it completed with no platoon collision and no fault."""
    return (summary.get("status") == "completed" and not summary.get("platoon_collisions", summary.get("collisions"))
            and not summary.get("faults"))


# --- the summary --------------------------------------------------------------------------------
def build_summary(run: Run, status: str, cause: str) -> dict:
    """The run's figures for ``summary.json``; writes ``vehicles.csv`` and the limit-change files."""
    import pandas as pd

    p, dt = run.p, run.dt
    several = len(p.platoons) > 1
    frames = run.until["vehicles"] if run.until else [st.frame(pp.ids) for st, pp in zip(run.stats, p.platoons)]
    if several:
        for f, pp in zip(frames, p.platoons):
            f.insert(0, "platoon", pp.config.id)
    per_vehicle = pd.concat(frames, ignore_index=True)
    write_csv(p.out_dir / "vehicles.csv", per_vehicle)
    summary = RunningStats.summary(per_vehicle)
    members = {i for pp in p.platoons for i in pp.ids}
    first = p.platoons[0]
    pairs = {(c.collider, c.victim) for c in run.collisions}
    summary.update({
        "status": status, "cause": cause, "vehicles": len(per_vehicle), "steps": run.steps,
        "time_end": run.steps * dt, "time_reached": run.time_reached, "step_length": dt,
        "time_headway": float(first.config.time_headway),
        "collisions": len(pairs),
        "platoon_collisions": len({(a, b) for a, b in pairs if a in members or b in members}),
        "collision_events": [c.__dict__ for c in run.collisions[:100]],
        "faults": run.faults[:100],
        "background_vehicles": len(run.departed - members),
        "profile_lipschitz": first.profile.lipschitz, "profile_v_min": first.profile.v_min,
        "sumo_version": run.sumo_version, "package_version": __version__,
        "sumo_warnings": count_warnings(p.out_dir / "sumo.log"),
        "sumo_command": portable_command(run.cmd, p.out_dir), "trajectory_rows": run.log.writer.rows_written,
        "loop_seconds": run.t_loop, "step_seconds": run.t_loop / run.steps if run.steps else None,
        "loop_cpu_seconds": run.cpu_loop,
    })
    if several:
        summary["platoons"] = {pp.config.id: RunningStats.summary(f) | {
            "vehicles": len(pp.ids), "time_headway": pp.config.time_headway} for f, pp in zip(frames, p.platoons)}
    if run.until:
        summary["metrics_until"] = {"time": run.until["time"], "reason": run.until["reason"],
                                    "note": "per-vehicle figures, the theorem's observed figures and the detector "
                                            "checks cover the run up to the first collision of a platoon vehicle"}
    _add_outcomes(summary, p, [c.outcome() for c in run.controllers])
    g = run.guarantees[0]
    per_vehicle = delta_by_vehicle(_until(iter_trajectory_columns(p.out_dir, ["time", *DELTA_COLUMNS]),
                                          run.until["time"] if run.until else None))
    summary["theorem"] = g.as_dict() | {"observed": observed(summary, g, per_vehicle, dt)}
    if several:
        summary["theorem_platoons"] = {pp.config.id: g.as_dict() for g, pp in zip(run.guarantees, p.platoons)}
    return summary


def _add_outcomes(summary: dict, p: Prepared, outcomes) -> None:
    """Limit changes (and their files), lane moves, the equilibrium start and capped steps, where there are any."""
    import pandas as pd

    changes = [ch for o in outcomes for ch in o.limit_changes]
    if changes:
        write_csv(p.out_dir / "limit_changes.csv", pd.DataFrame([c.__dict__ for c in changes]))
        summary["limit_changes"] = [c.__dict__ for c in changes[:100]]
        rebuilt = [{"platoon": pp.config.id, "time": t, "x": x, "v_desired": v}
                   for o, pp in zip(outcomes, p.platoons) for t, prof in o.profiles_rebuilt
                   for x, v in zip(prof.knots_x, prof.knots_v)]
        write_csv(p.out_dir / "profile_changes.csv",  # detectors.PROFILE_CHANGES_CSV
                  pd.DataFrame(rebuilt, columns=["platoon", "time", "x", "v_desired"]))
    moves = [m.record() | {"platoon": pp.config.id, "edge": pp.geometry.edges[m.edge_index]}
             for o, pp in zip(outcomes, p.platoons) for m in o.lane_moves]
    if moves:
        summary["lane_moves"] = moves
    if any(pp.equilibrium for pp in p.platoons):
        summary["equilibrium"] = {pp.config.id: pp.equilibrium for pp in p.platoons if pp.equilibrium}
    capped = sum(o.capped_steps for o in outcomes)
    if capped:
        summary["safety_capped_steps"] = capped
    closures = [c.__dict__ | {"platoon": pp.config.id} for o, pp in zip(outcomes, p.platoons) for c in o.closures]
    if closures:
        summary["lane_closures"] = closures


def _until(chunks, time: float | None):
    """Chunks of logged columns with only the rows up to ``time`` [s] (all of them for None)."""
    for chunk in chunks:
        if time is not None:
            keep = chunk["time"] <= time + 1e-9
            chunk = {k: v[keep] for k, v in chunk.items()}
        yield chunk


def _time_or_nan(kernel: SumoKernel) -> float:
    try:
        return kernel.time()
    except Exception:
        return float("nan")


def _raise_terminated(signum, frame):
    raise _Terminated()


def _install_sigterm():
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_terminated)


def _restore_sigterm(old) -> None:
    import signal

    if old is not None:
        signal.signal(signal.SIGTERM, old)


def _describe_collision(c) -> str:
    return f"collision at t = {c.time:.2f} s: {c.collider} hit {c.victim} on lane {c.lane} at {c.pos:.2f} m"


def _profile_frame(profile):
    import pandas as pd

    return pd.DataFrame({"x": profile.knots_x, "v_desired": profile.knots_v})

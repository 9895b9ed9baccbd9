"""The loop of a run: SUMO started, the platoons inserted and taken over, then one step after another.

:meth:`Loop.step` is one step, in order:

1. the fleet steps (:meth:`~sumo_platoon.sumo.step.fleet.Fleet.step`: members, read, road, law, actuator,
   caps, apply), exactly the step a user's script gets from ``attach_platoon``;
2. the state is checked (finite), shown in sumo-gui, folded into the statistics and logged;
3. SUMO steps; the hooks see the step; collisions are counted.
"""
from __future__ import annotations

import math
import time as wallclock

import numpy as np

from ..kernel import SumoError
from .gui import BranchColours
from .hooks import RunHook
from .measures import FleetMeasures


class VehicleLost(SumoError):
    """A platoon vehicle vanished from SUMO and ``on_vehicle_lost = "stop"``."""


class PluginError(Exception):
    """An exception raised by a run hook (user plugin code) during a run."""

    def __init__(self, hook, exc: BaseException):
        self.hook, self.exc = hook, exc
        super().__init__(f"{type(hook).__name__}: {type(exc).__name__}: {exc}")


class NonFiniteState(RuntimeError):
    """A platoon's state or command is not finite (an overflow): the run cannot go on."""


def call_hooks(hooks, method: str, *args, passthrough=()) -> None:
    """Call ``method`` of every hook; wrap what they raise (but ``passthrough`` types, e.g. SUMO's errors)."""
    for h in hooks:
        try:
            getattr(h, method)(*args)
        except passthrough:
            raise
        except Exception as exc:
            raise PluginError(h, exc) from exc


class Loop:
    """SUMO's start, the insertion and the steps of one run, with what they count.

    Parameters
    ----------
    p : Prepared
        The prepared scenario.
    kernel : SumoKernel
        The simulation (not started yet).
    fleet : Fleet
        The platoons, stepped as one.
    log : TrajectoryLog
        Where each step's rows go.
    hooks : list of RunHook
    gui : bool
        Colour the members by the law's branch in sumo-gui.
    bar : Progress
        The progress bar.
    """

    def __init__(self, p, kernel, fleet, log, hooks, gui: bool, bar):
        sc = p.scenario
        self.p = p
        self.kernel = kernel
        self.fleet = fleet
        self.log = log
        self.hooks = hooks
        # called every step: only the hooks that do something after a step
        self.stepping = [h for h in hooks if type(h).after_step is not RunHook.after_step]
        self.gui = gui
        self.bar = bar
        self.dt = float(sc.simulation.step_length)
        self.end = float(sc.simulation.end)
        self.commanded = sc.paper_law
        self.stop_on_collision = sc.simulation.on_collision == "stop"
        self.colours: BranchColours | None = None
        self.traffic = fleet.traffic
        self.measures = FleetMeasures(fleet, kernel, sc.safety, self.dt)
        self.members = {i for pp in p.platoons for i in pp.ids}
        self.steps = 0
        self.collisions: list = []
        self.departed: set[str] = set()
        self.until: dict | None = None   # the first platoon collision: {time, reason, vehicles (frames frozen then)}
        self.collision_stop = None       # the collision that stopped the run (on_collision = "stop")
        self.t_loop = self.cpu_loop = 0.0
        self.time_reached: float | None = None

    def insert(self, cmd: list[str], enter) -> None:
        """Start SUMO and insert the platoons at t = dt without moving them; the fleet takes them over.

        ``enter(phase, detail)`` tells the run's supervision where it is.
        """
        kernel = self.kernel
        kernel.start(cmd)
        enter("insertion", "SUMO inserts the platoons")   # its first step: long for a large platoon
        kernel.step()
        self.departed.update(kernel.departed_ids())  # background traffic departing at t = 0 counts too
        present = set(kernel.vehicle_ids())
        missing = [i for pp in self.p.platoons for i in pp.ids if i not in present]
        if missing:
            raise SumoError(f"SUMO did not insert {len(missing)} platoon vehicle(s), first {missing[0]}; see sumo.log")
        self.fleet.attach()
        if self.gui:
            self.colours = BranchColours(kernel)
        call_hooks(self.hooks, "on_start", self.p, kernel, passthrough=kernel.errors)
        self.t_loop, self.cpu_loop = wallclock.perf_counter(), wallclock.process_time()

    @property
    def running(self) -> bool:
        """True while SUMO's time has not reached the scenario's end."""
        return self.kernel.time() < self.end - 0.5 * self.dt

    def step(self) -> bool:
        """One step of every platoon and of SUMO; False when the run must stop (empty, a collision that stops it).

        Three public stages, in order: the fleet's step, :meth:`record` and :meth:`advance` (a benchmark
        times them one by one).
        """
        st = self.fleet.step()   # members, read, road, law, actuator, caps, apply
        if st is None and self.traffic is None:
            return False
        if st is not None:
            self.record(st)
        return self.advance(st)

    def advance(self, st) -> bool:
        """SUMO's step, then the hooks, the collisions and the progress bar; False when a collision stops the run."""
        kernel = self.kernel
        kernel.step()
        self.steps += 1
        if self.stepping and st is not None:
            first = st.part(0) if st.platoons else st
            call_hooks(self.stepping, "after_step", self.p, kernel, first, passthrough=kernel.errors)
        new = kernel.collisions()
        if new:
            self.collisions += new
            self._first_contact(new)
            if self.stop_on_collision:
                self.collision_stop = new[0]
                return False
        self.departed.update(kernel.departed_ids())
        if self.bar.enabled:
            t = kernel.time()
            self.bar.show(t / self.end if self.end > 0 else 1.0, f"t={t:7.1f} s")
        return True

    def record(self, st) -> None:
        """A step's checks (finite), colours, statistics, safety measures and log."""
        bad = non_finite(st, self.commanded)
        if bad:
            raise NonFiniteState(bad)
        if self.colours is not None:
            self.colours.show([st])
        self.measures.update(st)
        self.log.log(self.kernel, st, self.steps)

    @property
    def safety(self):
        """The safety measures so far (:class:`~sumo_platoon.analysis.safety.SafetyAccumulator`)."""
        return self.measures.safety

    def _first_contact(self, new) -> None:
        """At the first contact of a platoon vehicle the per-vehicle figures are frozen: after it they mean nothing."""
        if self.until is not None:
            return
        mine = [c for c in new if self.ours(c.collider) or self.ours(c.victim)]
        if mine:
            c = mine[0]
            self.until = {"time": c.time, "reason": f"first collision: {c.collider} hit {c.victim}",
                          "vehicles": self.tables(), "safety": self.safety.totals()}
            self.log.deltas.until = c.time

    def ours(self, vehicle: str) -> bool:
        """A platoon member, or a vehicle the law drove in traffic."""
        return vehicle in self.members or (self.traffic is not None and vehicle in self.traffic.ever)

    def settle(self) -> None:
        """After the last step: members that arrived in it leave (and vanished ones are lost)."""
        time = self.kernel.time()
        arrived = self.kernel.arrived_ids_at(time)
        if len(self.fleet.members) and arrived:
            self.fleet.leave(time, arrived)

    def stop_clocks(self) -> None:
        """The loop's wall and CPU time, and the SUMO time reached."""
        self.t_loop = wallclock.perf_counter() - self.t_loop if self.t_loop else 0.0
        self.cpu_loop = wallclock.process_time() - self.cpu_loop if self.cpu_loop else 0.0
        self.time_reached = time_or_nan(self.kernel)

    def tables(self) -> list:
        """Each platoon's ``vehicles.csv`` rows, from the fleet's statistics (then the automated vehicles')."""
        return self.measures.tables()


def time_or_nan(kernel) -> float:
    try:
        return kernel.time()
    except Exception:
        return float("nan")


def non_finite(state, commanded: bool) -> str | None:
    """What is not finite in one step, naming the first vehicle and the time (None: all finite).

    Positions and speeds always; the law's acceleration and the commanded
    speed when the controller commands them (``commanded``).  One sum screens
    the whole step: only a step whose sum is not finite is searched.  Where the law commands, its
    acceleration alone is screened: it is computed from x, v and v_d(x) (a NaN or an infinity there
    reaches it), and the commanded speed v + a*dt is finite when both are.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        if commanded:
            if math.isfinite(state.feedback.accel.sum()):
                return None
        elif math.isfinite(state.x.sum() + state.speed.sum()):
            return None
    arrays = {"x": state.x, "speed": state.speed}
    if commanded:
        arrays |= {"acceleration": state.feedback.accel, "commanded speed": state.command_speed}
    for name, a in arrays.items():
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            j = bad[0]
            return (f"the {name} of vehicle {state.ids[j]} is {a[j]} at t = {state.time:.2f} s "
                    f"({bad.size} vehicle(s) in all): the law's numbers overflowed; lower the gains "
                    "or the perturbation")
    return None

"""SUMO's position update in numpy: the real controller driven without SUMO, for studies of many settings.

:class:`ReplicaKernel` has just the calls the platoon controller makes of its
kernel, and integrates as SUMO does under speed mode 0 on a straight road
with no other vehicle: Euler ``x += v_new*dt`` (SUMO's default) or ballistic
``x += (v_old + v_new)/2*dt``.  A scenario's platoon runs on it in a fraction
of SUMO's time (:func:`replica_run`), so a study can try dozens of laws, gains
or steps and confirm the best ones in SUMO.  ``tests/test_replica.py`` checks
that it reproduces SUMO's trajectories; the unit tests use it as their fake kernel.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..sumo.plugin import AttachedPlatoon, drive_platoon
from ..sumo.prepare.inputs import prepare


class ReplicaError(RuntimeError):
    """What a SUMO call raises for an unknown vehicle, here."""


class ReplicaKernel:
    """The kernel calls of the fleet (:class:`~sumo_platoon.sumo.step.fleet.Fleet`), with SUMO's update."""

    errors = (ReplicaError,)

    def __init__(self, ids, x0, y0, dt: float, ballistic: bool = False, route_end: float = np.inf):
        self.ids = list(ids)
        self.index = {v: i for i, v in enumerate(self.ids)}
        self.x0 = np.asarray(x0, dtype=float).copy()
        self.dist = np.zeros(len(self.ids))
        self.speed = np.asarray(y0, dtype=float).copy()
        self.command = self.speed.copy()
        self.dt = float(dt)
        self.ballistic = ballistic
        self.route_end = float(route_end)
        self.present = np.ones(len(self.ids), dtype=bool)
        self.arrived: tuple[str, ...] = ()    # what SUMO's getArrivedIDList says after the last step
        self._removed: list[str] = []
        self.t = 0.0

    def take_control(self, ids) -> None:
        pass

    def time(self) -> float:
        return self.t

    def arrived_ids_at(self, time: float) -> tuple[str, ...]:
        return self.arrived

    def vehicle_ids(self) -> tuple[str, ...]:
        return tuple(v for v, p in zip(self.ids, self.present) if p)

    def read_motion(self, ids):
        rows = [self.index[i] for i in ids]
        if not self.present[rows].all():
            raise ReplicaError("a vehicle is not known")
        return self.dist[rows].copy(), self.speed[rows].copy()

    def set_speeds(self, ids, speeds) -> None:
        self.command[[self.index[i] for i in ids]] = np.asarray(speeds, dtype=float)

    def remove(self, vehicle: str) -> None:
        """Take a vehicle out as ``vehicle.remove`` does: unknown at once, listed as arrived after the next step."""
        self.present[self.index[vehicle]] = False
        self._removed.append(vehicle)

    def step(self) -> None:
        old = self.speed
        self.speed = np.where(self.present, self.command, old)
        self.dist += (0.5 * (old + self.speed) if self.ballistic else self.speed) * self.dt
        self.t = round(self.t + self.dt, 9)
        done = self.present & (self.x0 + self.dist >= self.route_end)
        self.arrived = tuple(self._removed) + tuple(v for v, d in zip(self.ids, done) if d)
        self._removed = []
        self.present &= ~done


def drive(kernel: ReplicaKernel, ctl: AttachedPlatoon, steps: int):
    """``steps`` steps of the controller and the replica; the states, in order."""
    states = []
    for _ in range(steps):
        st = ctl.step()
        if st is None:
            break
        states.append(st)
        kernel.step()
    return states


def replica_run(sc) -> dict:
    """A scenario's first platoon on the replica: headway band [s], max |e1| [m/s], max |u| [m/s^2], min gap [m]."""
    with tempfile.TemporaryDirectory() as tmp:
        pp = prepare(sc, Path(tmp)).platoons[0]
    dt = sc.simulation.step_length
    kernel = ReplicaKernel(pp.ids, pp.x0, pp.y0, dt, sc.simulation.integrator == "ballistic")
    ctl = drive_platoon(kernel, pp.ids, pp.profile, pp.config.time_headway, dt, pp.x0, pp.config.vehicle_length,
                        options=sc.control_options())
    states = drive(kernel, ctl, int(round(sc.simulation.end / dt)))
    h = np.concatenate([st.headway[1:] for st in states])
    return {"headway_min": float(h.min()), "headway_max": float(h.max()),
            "max_speed_error": max(float(np.abs(st.feedback.speed_error).max()) for st in states),
            "max_abs_accel": max(float(np.abs(st.feedback.accel).max()) for st in states),
            "min_gap": min(float(np.nanmin(st.gap)) for st in states)}

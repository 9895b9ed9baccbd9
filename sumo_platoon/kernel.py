"""The one module that talks to SUMO (libsumo or traci).

Everything else in the package works on numpy arrays; this thin layer turns
them into per-vehicle SUMO calls and back.  With libsumo, plain getters are
cheaper than subscriptions (measured: see ``tools/bench.py``), so reads are
one getter per vehicle and variable.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Speed mode with every SUMO check off (safe speed, accel/decel bounds,
#: right of way, red lights): setSpeed then applies the commanded speed exactly.
SPEED_MODE_RAW = 0
#: Lane change mode that forbids SUMO's own lane changes.
LANE_CHANGE_MODE_NONE = 0


class SumoError(RuntimeError):
    """SUMO failed to start or failed during a run."""


@dataclass
class CollisionEvent:
    time: float      # [s]
    collider: str
    victim: str
    kind: str        # SUMO's collision type
    lane: str
    pos: float       # [m] lane position


def _import_backend(name: str):
    if name == "libsumo":
        import libsumo as backend
    elif name == "traci":
        import traci as backend
    else:
        raise ValueError(f"unknown SUMO backend {name!r}: use 'libsumo' or 'traci'")
    return backend


def sumo_exceptions(backend) -> tuple[type, ...]:
    """Exception types a SUMO call may raise with this backend."""
    excs = [getattr(backend, "TraCIException", RuntimeError)]
    if hasattr(backend, "FatalTraCIError"):
        excs.append(backend.FatalTraCIError)
    return tuple(excs)


class SumoKernel:
    """A SUMO simulation: start, step, batched reads and writes of vehicles.

    Parameters
    ----------
    backend : {"libsumo", "traci"} or module
        ``libsumo`` (in-process, fastest, one simulation per process) or
        ``traci`` (socket; needed for sumo-gui).  An already connected traci
        module or connection may be passed too (the plugin case).
    """

    def __init__(self, backend="libsumo"):
        self.sumo = _import_backend(backend) if isinstance(backend, str) else backend
        self.errors = sumo_exceptions(self.sumo)
        self._started = False
        # over a socket one subscription per vehicle beats two getters by far
        self.subscribe = "libsumo" not in getattr(self.sumo, "__name__", "")
        self._subscribed: set[str] = set()

    # --- life cycle -------------------------------------------------------
    def start(self, cmd: list[str]) -> None:
        try:
            self.sumo.start(cmd)
        except Exception as exc:  # SUMO reports bad options/files as exceptions
            raise SumoError(f"SUMO did not start: {exc}") from None
        self._started = True

    def close(self) -> None:
        if self._started:
            try:
                self.sumo.close()
            except Exception:
                pass
            self._started = False

    def step(self) -> None:
        self.sumo.simulationStep()

    def time(self) -> float:
        return self.sumo.simulation.getTime()

    def version(self) -> str:
        try:
            return str(self.sumo.getVersion()[1])
        except Exception:
            return "unknown"

    # --- vehicles ---------------------------------------------------------
    def vehicle_ids(self) -> tuple[str, ...]:
        return tuple(self.sumo.vehicle.getIDList())

    def departed_ids(self) -> tuple[str, ...]:
        return tuple(self.sumo.simulation.getDepartedIDList())

    def arrived_ids(self) -> tuple[str, ...]:
        return tuple(self.sumo.simulation.getArrivedIDList())

    def read_motion(self, ids) -> tuple[np.ndarray, np.ndarray]:
        """Odometer [m] and speed [m/s] of each vehicle in ``ids``."""
        v = self.sumo.vehicle
        if self.subscribe:
            from traci.constants import VAR_DISTANCE, VAR_SPEED

            for i in ids:
                if i not in self._subscribed:
                    v.subscribe(i, (VAR_DISTANCE, VAR_SPEED))
                    self._subscribed.add(i)
            res = v.getAllSubscriptionResults()
            dist = np.fromiter((res[i][VAR_DISTANCE] for i in ids), float, len(ids))
            speed = np.fromiter((res[i][VAR_SPEED] for i in ids), float, len(ids))
            return dist, speed
        dist = np.fromiter((v.getDistance(i) for i in ids), float, len(ids))
        speed = np.fromiter((v.getSpeed(i) for i in ids), float, len(ids))
        return dist, speed

    def read_location(self, ids) -> tuple[list[str], np.ndarray]:
        """Edge id and lane index of each vehicle."""
        v = self.sumo.vehicle
        return [v.getRoadID(i) for i in ids], np.fromiter((v.getLaneIndex(i) for i in ids), int, len(ids))

    def set_speeds(self, ids, speeds) -> None:
        """Command each vehicle's speed for the next step [m/s]."""
        set_speed = self.sumo.vehicle.setSpeed
        for i, s in zip(ids, speeds.tolist()):
            set_speed(i, s)

    def take_control(self, ids, speed_mode=SPEED_MODE_RAW, lane_change_mode=LANE_CHANGE_MODE_NONE) -> None:
        """Turn SUMO's own speed checks and lane changes off for ``ids``."""
        v = self.sumo.vehicle
        for i in ids:
            v.setSpeedMode(i, speed_mode)
            v.setLaneChangeMode(i, lane_change_mode)

    def release(self, ids) -> None:
        """Give vehicles back to SUMO's car-following model."""
        v = self.sumo.vehicle
        for i in ids:
            v.setSpeed(i, -1)
            v.setSpeedMode(i, 31)

    def lane_positions(self, ids) -> tuple[list[str], np.ndarray]:
        """Lane id and lane position [m] of each vehicle."""
        v = self.sumo.vehicle
        return [v.getLaneID(i) for i in ids], np.fromiter((v.getLanePosition(i) for i in ids), float, len(ids))

    def routes(self, ids) -> list[tuple[str, ...]]:
        """Each vehicle's route (edge ids)."""
        return [tuple(self.sumo.vehicle.getRoute(i)) for i in ids]

    def lengths(self, ids) -> np.ndarray:
        """Vehicle lengths [m]."""
        return np.fromiter((self.sumo.vehicle.getLength(i) for i in ids), float, len(ids))

    def leaders(self, ids, sensor_range: float) -> tuple[list[str], np.ndarray]:
        """What an on-board radar sees: id of the vehicle ahead and its bumper gap [m].

        SUMO's ``getLeader`` measures from the ego's front plus its minGap to
        the leader's rear; the minGap is added back.  No vehicle within
        ``sensor_range`` [m]: id ``""`` and gap NaN.
        """
        v = self.sumo.vehicle
        out_id, out_gap = [], np.full(len(ids), np.nan)
        for j, i in enumerate(ids):
            hit = v.getLeader(i, sensor_range)
            if hit and hit[0] and hit[1] <= sensor_range:
                out_id.append(hit[0])
                out_gap[j] = hit[1] + v.getMinGap(i)
            else:
                out_id.append("")
        return out_id, out_gap

    def speeds(self, ids) -> np.ndarray:
        """Speed [m/s] of arbitrary vehicles (not necessarily subscribed)."""
        return np.fromiter((self.sumo.vehicle.getSpeed(i) for i in ids), float, len(ids))

    def lane_max_speeds(self, lane_ids) -> np.ndarray:
        """Current speed limit [m/s] of each lane (VSS and setMaxSpeed included)."""
        return np.fromiter((self.sumo.lane.getMaxSpeed(i) for i in lane_ids), float, len(lane_ids))

    def change_lanes(self, ids, lane_index: int, duration: float) -> None:
        """Ask each vehicle to move to ``lane_index`` of its edge and stay there for ``duration`` [s]."""
        for i in ids:
            self.sumo.vehicle.changeLane(i, int(lane_index), float(duration))

    def lane_vehicles(self, lane_id: str) -> tuple[list[str], np.ndarray]:
        """Vehicles on a lane and their lane positions [m]."""
        ids = list(self.sumo.lane.getLastStepVehicleIDs(lane_id))
        return ids, np.fromiter((self.sumo.vehicle.getLanePosition(i) for i in ids), float, len(ids))

    def option(self, name: str) -> str:
        """A SUMO option's value as SUMO holds it (for example ``net-file``)."""
        return self.sumo.simulation.getOption(name)

    def step_length(self) -> float:
        return float(self.sumo.simulation.getDeltaT())

    def collisions(self) -> list[CollisionEvent]:
        t = self.time()
        return [CollisionEvent(t, c.collider, c.victim, c.type, c.lane, c.pos)
                for c in self.sumo.simulation.getCollisions()]


def step_listener(callback):
    """A ``traci.StepListener`` that calls ``callback()`` after every ``traci.simulationStep``."""
    import traci

    class _Listener(traci.StepListener):
        def step(self, t=0):
            callback()
            return True

    return _Listener()

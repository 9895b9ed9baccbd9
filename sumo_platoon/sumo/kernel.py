"""The one module that talks to SUMO (libsumo or traci).

Everything else in the package works on numpy arrays; this thin layer turns
them into per-vehicle SUMO calls and back.  Reads are one plain getter per
vehicle and variable (no subscriptions), driven by ``map`` so that the
per-vehicle loop runs in C, and with libsumo the compiled entry points
(``_libsumo.vehicle_getSpeed``...) are called directly
(:func:`hot_vehicle_calls`).  Why, and what it costs: docs/design-decisions.md.
"""
from __future__ import annotations

import contextlib
import itertools
import math
import operator
import os
import subprocess
import sys
from collections import deque
from dataclasses import dataclass
from types import SimpleNamespace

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
    collider_speed: float = float("nan")   # [m/s] at the contact
    victim_speed: float = float("nan")     # [m/s]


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


#: The per-vehicle calls of the hot path.
_HOT_CALLS = ("getDistance", "getSpeed", "setSpeed", "getLaneID", "getLaneIndex", "getLeader", "getRouteID",
              "getLength", "getLanePosition", "getRouteIndex", "getTypeID", "getFollowSpeed", "setSpeedMode",
              "setLaneChangeMode")


def hot_vehicle_calls(backend) -> SimpleNamespace:
    """The cheapest callables for the per-vehicle calls of each step.

    libsumo's compiled entry points (``_libsumo.vehicle_getSpeed``...) where
    they exist, else the backend's ``vehicle.getSpeed``... (traci).
    """
    compiled = getattr(backend, "_libsumo", None)
    calls = {}
    for name in _HOT_CALLS:
        fast = getattr(compiled, f"vehicle_{name}", None) if compiled is not None else None
        calls[name] = fast if callable(fast) else getattr(backend.vehicle, name)
    return SimpleNamespace(**calls)


_first, _second = operator.itemgetter(0), operator.itemgetter(1)


class _RoadReads:
    """What is around the vehicles, for :class:`SumoKernel`: lane codes, lane limits and permissions, the vehicle
    ahead."""

    def read_location(self, ids) -> tuple[np.ndarray, np.ndarray]:
        """Edge id (object array) and lane index of each vehicle."""
        codes = self.read_lanes(ids)
        return np.array(self.lane_edges, dtype=object)[codes], self.lane_indices(codes)

    def read_lanes(self, ids) -> np.ndarray:
        """A code for the lane of each vehicle: :attr:`lane_edges` ``[code]`` is its edge id,
        :meth:`lane_indices` its lane index.

        One ``getLaneID`` call per vehicle (half the cost of ``getRoadID`` plus
        ``getLaneIndex``); each lane id is resolved to its edge and index the
        first time it is seen, then looked up by a dict in C (``map``).
        """
        lane_ids = list(map(self.hot.getLaneID, ids))
        try:
            return np.fromiter(map(self._lane_code.__getitem__, lane_ids), np.int64, len(lane_ids))
        except KeyError:
            for lane_id in set(lane_ids) - self._lane_code.keys():
                self._add_lane(lane_id, ids[lane_ids.index(lane_id)])
            return np.fromiter(map(self._lane_code.__getitem__, lane_ids), np.int64, len(lane_ids))

    def lane_indices(self, codes) -> np.ndarray:
        """Lane index of each lane code of :meth:`read_lanes` (-1: not on a lane)."""
        return self._lane_index[codes]

    def _add_lane(self, lane_id: str, vehicle: str) -> None:
        """Remember the edge id and index of a lane id seen for the first time (on ``vehicle``)."""
        if lane_id:
            edge, index = self.sumo.lane.getEdgeID(lane_id), self.hot.getLaneIndex(vehicle)
        else:  # SUMO's empty lane id: not on a lane
            edge, index = self.sumo.vehicle.getRoadID(vehicle), -1
        self._lane_code[lane_id] = len(self._lane_code)
        self.lane_names.append(lane_id)
        self.lane_edges.append(edge)
        self._lane_index = np.append(self._lane_index, index)

    def disallowed(self, lane_ids) -> list[tuple[str, ...]]:
        """The vehicle classes each lane forbids now (a rerouter's closingLaneReroute, ``lane.setDisallowed``)."""
        get = self.sumo.lane.getDisallowed
        return [tuple(get(lane)) for lane in lane_ids]

    def lane_positions(self, ids) -> tuple[list[str], np.ndarray]:
        """Lane id and lane position [m] of each vehicle."""
        hot = self.hot
        return list(map(hot.getLaneID, ids)), np.fromiter(map(hot.getLanePosition, ids), float, len(ids))

    def lane_position(self, vehicle: str) -> tuple[str, float]:
        """One vehicle's lane id and lane position [m] (plain calls: for one vehicle cheaper than
        :meth:`lane_positions`)."""
        return self.hot.getLaneID(vehicle), self.hot.getLanePosition(vehicle)

    def lane_max_speeds(self, lane_ids) -> np.ndarray:
        """Current speed limit [m/s] of each lane (VSS and setMaxSpeed included)."""
        return np.fromiter(map(self._lane_max_speed, lane_ids), float, len(lane_ids))

    def lane_limits(self, lane_ids) -> list[float]:
        """:meth:`lane_max_speeds` as a list (a per-step poll compares it without numpy)."""
        return list(map(self._lane_max_speed, lane_ids))

    def lateral_positions(self, ids) -> np.ndarray:
        """Each vehicle's lateral offset from its lane's centre [m] (left positive)."""
        return np.fromiter(map(self.sumo.vehicle.getLateralLanePosition, ids), float, len(ids))

    def lane_vehicles(self, lane_id: str) -> tuple[list[str], np.ndarray]:
        """Vehicles on a lane and their lane positions [m]."""
        ids = list(self.sumo.lane.getLastStepVehicleIDs(lane_id))
        return ids, np.fromiter((self.sumo.vehicle.getLanePosition(i) for i in ids), float, len(ids))

    def leader_gaps(self, ids, sensor_range) -> tuple[list, np.ndarray]:
        """SUMO's vehicle ahead of each vehicle within ``sensor_range`` [m] (one number, or an array of one per
        vehicle) and the gap to it from the ego's front plus its minGap [m] (SUMO's own measure): id ``""`` and gap
        NaN where there is none."""
        n = len(ids)
        scalar = np.ndim(sensor_range) == 0
        ranges = itertools.repeat(float(sensor_range), n) if scalar else sensor_range.tolist()
        hits = list(map(self.hot.getLeader, ids, ranges))
        if None in hits:   # traci's getLeader says None for no leader; libsumo's compiled call ("", -1)
            ranges = [float(sensor_range)] * n if scalar else ranges
            leaders = [h[0] if h and h[1] <= r else "" for h, r in zip(hits, ranges)]
            gaps = np.fromiter((h[1] if h and h[0] and h[1] <= r else np.nan for h, r in zip(hits, ranges)), float, n)
            return leaders, gaps
        leaders = list(map(_first, hits))
        dist = np.fromiter(map(_second, hits), float, n)
        beyond = ~(dist <= sensor_range)
        if beyond.any():   # SUMO may report a leader further than asked
            for j in np.flatnonzero(beyond).tolist():
                leaders[j] = ""
        seen = np.fromiter(map(bool, leaders), bool, n)
        return leaders, np.where(seen, dist, np.nan)

    def leader_of(self, vid: str, sensor_range: float) -> tuple[str, float, float]:
        """One vehicle's SUMO leader within ``sensor_range`` [m]: its id, the gap from the ego's front plus its
        minGap [m] and its speed [m/s]; ``("", nan, nan)`` where there is none (plain Python: for a few vehicles
        cheaper than :meth:`leader_gaps`)."""
        hit = self.hot.getLeader(vid, float(sensor_range))
        if not hit or not hit[0] or not hit[1] <= sensor_range:
            return "", math.nan, math.nan
        return hit[0], hit[1], self.hot.getSpeed(hit[0])

    def min_gaps(self, ids) -> np.ndarray:
        """Each vehicle's minGap [m] (SUMO measures the gap to the leader from the front plus it)."""
        return np.fromiter((self.sumo.vehicle.getMinGap(i) for i in ids), float, len(ids))

    def acceleration_limits(self, vehicle: str) -> tuple[float, float]:
        """A vehicle's accel [m/s^2] and maxSpeed [m/s]: what bounds its car-following model's next speed."""
        v = self.sumo.vehicle
        return v.getAccel(vehicle), v.getMaxSpeed(vehicle)

    def apparent_decels(self, ids) -> np.ndarray:
        """Each vehicle's apparentDecel [m/s^2]: the braking that a vehicle behind it assumes in its safe speed."""
        return np.fromiter(map(self.sumo.vehicle.getApparentDecel, ids), float, len(ids))

    def follow_speeds(self, ids, speeds, gaps, leader_speeds, leader_decels, leaders) -> np.ndarray:
        """SUMO's safe speed [m/s] of each vehicle behind its leader (``vehicle.getFollowSpeed``: its own
        car-following model, tau and update method), at its speed, ``gaps`` [m] from its front plus its minGap;
        ``leader_decels`` [m/s^2] a list."""
        return np.fromiter(map(self.hot.getFollowSpeed, ids, speeds.tolist(), gaps.tolist(), leader_speeds.tolist(),
                               leader_decels, leaders), float, len(ids))


class _VehicleWrites:
    """The writes of :class:`SumoKernel`: speeds, modes, lanes, vTypes, taking vehicles over and giving them back."""

    def set_speeds(self, ids, speeds) -> None:
        """Command each vehicle's speed for the next step [m/s]."""
        deque(map(self.hot.setSpeed, ids, speeds.tolist()), maxlen=0)

    def take_control(self, ids, speed_mode=SPEED_MODE_RAW, lane_change_mode=LANE_CHANGE_MODE_NONE) -> None:
        """Turn SUMO's own speed checks and lane changes off for ``ids`` (or set the modes given)."""
        hot = self.hot
        for i in ids:
            hot.setSpeedMode(i, speed_mode)
            hot.setLaneChangeMode(i, lane_change_mode)

    def set_colour(self, vehicle: str, rgba) -> None:
        """Colour one vehicle in sumo-gui (RGBA, 0..255)."""
        self.sumo.vehicle.setColor(vehicle, tuple(int(c) for c in rgba))

    def move_to(self, vehicle: str, lane_id: str, position: float) -> None:
        """Put a vehicle on ``lane_id`` at lane position ``position`` [m] (a lateral move, no travel)."""
        self.sumo.vehicle.moveTo(vehicle, lane_id, float(position))

    def set_parameters(self, ids, parameters: dict) -> None:
        """``vehicle.setParameter(id, key, value)`` for each vehicle and key (e.g. a car-following model's)."""
        set_parameter = self.sumo.vehicle.setParameter
        for i in ids:
            for key, value in parameters.items():
                set_parameter(i, key, str(value))

    def keep_lane(self, ids, lane_change_mode=LANE_CHANGE_MODE_NONE) -> None:
        """Forbid SUMO's own lane changes for ``ids``, leaving its speed control on."""
        v = self.sumo.vehicle
        for i in ids:
            v.setLaneChangeMode(i, lane_change_mode)

    def remove_vehicles(self, ids) -> None:
        """Take vehicles out of the simulation (SUMO then lists them among the arrived ones)."""
        for i in ids:
            self.sumo.vehicle.remove(i)

    def release(self, ids) -> None:
        """Give vehicles back to SUMO's car-following model."""
        hot = self.hot
        for i in ids:
            hot.setSpeed(i, -1)
            hot.setSpeedMode(i, 31)

    def switch_type(self, vehicle: str, type_id: str, from_type: str | None = None) -> None:
        """Give a vehicle the vType ``type_id``; with ``from_type``, a copy of that type made the first time."""
        if from_type is not None and type_id not in self._types:
            self._types.update(self.sumo.vehicletype.getIDList())
            if type_id not in self._types:
                self.sumo.vehicletype.copy(from_type, type_id)
                self._types.add(type_id)
        self.sumo.vehicle.setType(vehicle, type_id)

    def set_following(self, vehicle: str, tau: float | None, min_gap: float, speed_factor: float) -> None:
        """A vehicle's own reaction time tau [s] (None: its vType's), minGap [m] and speed factor (SUMO's safe
        speed follows them, and it never drives faster than its lane's limit times the speed factor).

        The tau is also what the vehicle asks of others: a lane changer needs the secure gap of its new
        follower's car-following model, about the follower's speed times its tau."""
        v = self.sumo.vehicle
        if tau is not None:
            v.setTau(vehicle, float(tau))
        v.setMinGap(vehicle, float(min_gap))
        v.setSpeedFactor(vehicle, float(speed_factor))

    def set_speed_mode(self, vehicle: str, speed_mode: int) -> None:
        """One vehicle's SUMO speed mode (bit 0: SUMO's safe speed)."""
        self.sumo.vehicle.setSpeedMode(vehicle, int(speed_mode))

    def change_lanes(self, ids, lane_index: int, duration: float) -> None:
        """Ask each vehicle to move to ``lane_index`` of its edge and stay there for ``duration`` [s]."""
        for i in ids:
            self.sumo.vehicle.changeLane(i, int(lane_index), float(duration))


class SumoKernel(_RoadReads, _VehicleWrites):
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
        self.hot = hot_vehicle_calls(self.sumo)
        compiled = getattr(self.sumo, "_libsumo", None)
        self._lane_max_speed = getattr(compiled, "lane_getMaxSpeed", None) or self.sumo.lane.getMaxSpeed
        # lane ids seen so far -> code; each code's lane id, edge id and lane index
        self._lane_code: dict[str, int] = {}
        self.lane_names: list[str] = []
        self.lane_edges: list[str] = []
        self._lane_index = np.empty(0, dtype=np.int64)
        self._started = False
        # over a socket one subscription per vehicle beats two getters by far
        self.subscribe = "libsumo" not in getattr(self.sumo, "__name__", "")
        self._subscribed: set[str] = set()
        self._arrived: tuple[float, tuple[str, ...]] | None = None   # (SUMO time, arrived ids) last asked
        self.process = None   # the SUMO process traci started (None with libsumo)
        self._types: set[str] = set()   # vType ids known to exist

    # --- life cycle -------------------------------------------------------
    def start(self, cmd: list[str]) -> None:
        """Start SUMO; a failure is a SumoError with SUMO's own ``Error:`` lines (libsumo says only
        "Process Error": its reasons go to the process's stderr, copied here as they pass)."""
        in_process = "libsumo" in getattr(self.sumo, "__name__", "")
        seen = _StderrCopy() if in_process else None
        try:
            if self.subscribe:
                # a port of our own: traci then gives up at once when SUMO dies while starting (a sumo-gui
                # without a display, a bad option) instead of starting it again for a minute
                # the process is ours (traci.start keeps it to itself): --gui-keep waits for it
                port = self.sumo.getFreeSocketPort()
                self.process = subprocess.Popen([*cmd, "--remote-port", str(port)])
                try:
                    self.sumo.init(port, proc=self.process)
                except BaseException:
                    self.process.kill()
                    self.process.wait()
                    raise
            else:
                with seen if seen is not None else contextlib.nullcontext():
                    self.sumo.start(cmd)
        except Exception as exc:  # SUMO reports bad options/files as exceptions
            reasons = seen.errors() if seen is not None else []
            raise SumoError(f"SUMO did not start: {'; '.join(reasons) if reasons else exc}") from None
        self._started = True

    def close(self, wait: bool = True) -> None:
        """End the connection (SUMO ends too; a sumo-gui that already quit is fine).

        ``wait=False`` (traci): do not wait for SUMO's process to end (a sumo-gui kept open does not).
        """
        if self._started:
            try:
                self.sumo.close(wait) if self.subscribe else self.sumo.close()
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

    def arrived_ids_at(self, time: float) -> tuple[str, ...]:
        """:meth:`arrived_ids` of the step that ended at ``time`` [s], asked of SUMO once per step.

        Every platoon asks at each step; with many platoons one call serves them all.
        Keyed by the time (not by :meth:`step`) so that it stays right when a user's
        script steps SUMO itself.
        """
        if self._arrived is None or self._arrived[0] != time:
            self._arrived = (time, self.arrived_ids())
        return self._arrived[1]

    def read_motion(self, ids) -> tuple[np.ndarray, np.ndarray]:
        """Odometer [m] and speed [m/s] of each vehicle in ``ids`` (a list is fastest with libsumo)."""
        v = self.sumo.vehicle
        if self.subscribe:
            from traci.constants import VAR_DISTANCE, VAR_SPEED

            for i in ids:
                if i not in self._subscribed:
                    v.subscribe(i, (VAR_DISTANCE, VAR_SPEED))
                    self._subscribed.add(i)
            res = v.getAllSubscriptionResults()
            missing = [i for i in ids if i not in res]
            if missing:   # gone since the last step: what a getter would say
                raise self.errors[0](f"Vehicle '{missing[0]}' is not known")
            dist = np.fromiter((res[i][VAR_DISTANCE] for i in ids), float, len(ids))
            speed = np.fromiter((res[i][VAR_SPEED] for i in ids), float, len(ids))
            return dist, speed
        hot, n = self.hot, len(ids)
        return np.fromiter(map(hot.getDistance, ids), float, n), np.fromiter(map(hot.getSpeed, ids), float, n)

    def odometer_and_length(self, vehicle: str) -> tuple[float, float]:
        """One vehicle's odometer [m], read as :meth:`read_motion` reads it, and its length [m]."""
        dist = self.read_motion([vehicle])[0][0] if self.subscribe else self.hot.getDistance(vehicle)
        return dist, self.hot.getLength(vehicle)

    def vehicle_classes(self, ids) -> list[str]:
        """SUMO's vehicle class of each vehicle (``passenger``, ``truck``...)."""
        return [self.sumo.vehicle.getVehicleClass(i) for i in ids]

    def read_accel(self, ids) -> np.ndarray:
        """SUMO's acceleration of each vehicle over the last step [m/s^2]."""
        v = self.sumo.vehicle
        return np.fromiter((v.getAcceleration(i) for i in ids), float, len(ids))

    def routes(self, ids) -> list[tuple[str, ...]]:
        """Each vehicle's route (edge ids)."""
        return [tuple(self.sumo.vehicle.getRoute(i)) for i in ids]

    def lengths(self, ids) -> np.ndarray:
        """Vehicle lengths [m]."""
        return np.fromiter(map(self.hot.getLength, ids), float, len(ids))

    def max_speeds(self, ids) -> np.ndarray:
        """The vehicles' maxSpeed [m/s] (their vType's)."""
        return np.fromiter(map(self.sumo.vehicle.getMaxSpeed, ids), float, len(ids))

    def type_ids(self, ids) -> list[str]:
        """Each vehicle's vType id."""
        return list(map(self.hot.getTypeID, ids))

    def route_ids(self, ids) -> list[str]:
        """Each vehicle's route id (a rerouter or ``setRoute`` gives it a new one)."""
        return list(map(self.hot.getRouteID, ids))

    def route_indices(self, ids) -> np.ndarray:
        """The index of each vehicle's current edge in its route."""
        return np.fromiter(map(self.hot.getRouteIndex, ids), np.int64, len(ids))

    def teleports(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The vehicles whose teleport started, and ended, in the last step."""
        sim = self.sumo.simulation
        return tuple(sim.getStartingTeleportIDList()), tuple(sim.getEndingTeleportIDList())

    def speeds(self, ids) -> np.ndarray:
        """Speed [m/s] of arbitrary vehicles (not necessarily subscribed)."""
        return np.fromiter(map(self.hot.getSpeed, ids), float, len(ids))

    def option(self, name: str) -> str:
        """A SUMO option's value as SUMO holds it (for example ``net-file``)."""
        return self.sumo.simulation.getOption(name)

    def step_length(self) -> float:
        return float(self.sumo.simulation.getDeltaT())

    def collisions(self) -> list[CollisionEvent]:
        found = self.sumo.simulation.getCollisions()
        if not found:  # the usual step: no second call for the time
            return []
        t = self.time()
        return [CollisionEvent(t, c.collider, c.victim, c.type, c.lane, c.pos, c.colliderSpeed, c.victimSpeed)
                for c in found]


class _StderrCopy:
    """Within the block, what is written to file descriptor 2 (SUMO's C++ ``std::cerr``) is kept as well."""

    def __enter__(self):
        import sys
        import tempfile

        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc):
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode(errors="replace")
        self._file.close()
        if self.text:
            os.write(2, self.text.encode())   # the user still sees what SUMO said

    def errors(self) -> list[str]:
        return [ln[len("Error:"):].strip() for ln in getattr(self, "text", "").splitlines() if ln.startswith("Error:")]


@contextlib.contextmanager
def messages_to_log_only():
    """While SUMO runs, its messages reach its ``--log`` file but not the terminal.

    SUMO writes each warning (one per collision, for instance) both to stderr
    and to the log; a run with many collisions would flood the terminal.  The
    process's file descriptor 2 goes to the null device meanwhile (SUMO's
    writes, in process with libsumo or from a traci child, which inherits it),
    and ``sys.stderr`` is a stream on the terminal's stderr, so the package's
    own messages and the progress bar still show.
    """
    fd = 2   # the process's stderr, whatever sys.stderr is (a test's capture object, say)
    try:
        sys.stderr.flush()
        swap = sys.stderr.fileno() == fd
    except (AttributeError, OSError, ValueError):
        swap = False
    try:
        saved = os.dup(fd)
    except OSError:   # no stderr at all
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, fd)
    os.close(null)
    old = sys.stderr
    if swap:   # the package's own messages keep going where stderr went
        sys.stderr = os.fdopen(os.dup(saved), "w", buffering=1)
    try:
        yield
    finally:
        if swap:
            sys.stderr.flush()
            sys.stderr.close()
            sys.stderr = old
        os.dup2(saved, fd)
        os.close(saved)


def count_warnings(log_path) -> int:
    """SUMO's warnings in its log file (0 when there is none)."""
    try:
        with open(log_path, encoding="utf-8", errors="replace") as f:
            return sum(line.startswith("Warning:") for line in f)
    except OSError:
        return 0


def step_listener(callback):
    """A ``traci.StepListener`` that calls ``callback()`` after every ``traci.simulationStep``."""
    import traci

    class _Listener(traci.StepListener):
        def step(self, t=0):
            callback()
            return True

    return _Listener()

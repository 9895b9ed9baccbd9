"""The measurements, each in a child process of its own (the package is the version's, by PYTHONPATH)."""
from __future__ import annotations

import json
import os
import functools
import resource
import shlex
import time
from pathlib import Path

from scenarios import cacc_routes, motorway_profile


# --- child measurements (each in its own process; the package is the version's, by PYTHONPATH) -------
class Missing(Exception):
    """The version measured lacks a public method a part drives: that part measures the working tree alone."""


def _started(scenario: Path, out: Path, overrides=None):
    """The working tree's preparation of a scenario, SUMO started on it and its first step done."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.kernel import SumoKernel
    from sumo_platoon.sumo.prepare.command import sumo_command
    from sumo_platoon.sumo.prepare.inputs import prepare

    sc = load_scenario(scenario, overrides)
    p = prepare(sc, out)
    kernel = SumoKernel("libsumo")
    kernel.start(sumo_command(p))
    kernel.step()  # inserts the platoons
    return sc, p, kernel


def _loop_cpu(kernel, steps: int, each=None) -> dict:
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        if each is not None:
            each()
        kernel.step()
    return {"step_seconds": (time.perf_counter() - t0) / steps, "step_cpu_seconds": (time.process_time() - c0) / steps}


def child_bare(scenario: Path, out: Path, steps: int) -> dict:
    """SUMO stepping the platoons with its own car-following model, nothing else."""
    _, p, kernel = _started(scenario, out)
    res = _loop_cpu(kernel, steps)
    kernel.close()
    return res | {"vehicles": sum(len(pp.ids) for pp in p.platoons)}


def child_floor(scenario: Path, out: Path, steps: int) -> dict:
    """The libsumo I/O floor: read odometer and speed, set speed, for every platoon vehicle, no law."""
    from collections import deque

    import numpy as np

    _, p, kernel = _started(scenario, out)
    ids = [i for pp in p.platoons for i in pp.ids]
    kernel.take_control(ids)  # same speed mode as the controlled loop
    v = kernel.hot  # the cheapest per-vehicle calls the backend offers (libsumo's compiled ones)
    n = len(ids)

    def io():
        np.fromiter(map(v.getDistance, ids), float, n)
        speed = np.fromiter(map(v.getSpeed, ids), float, n)
        deque(map(v.setSpeed, ids, speed.tolist()), maxlen=0)

    res = _loop_cpu(kernel, steps, io)
    kernel.close()
    return res | {"vehicles": n}


def child_controlled(scenario: Path, out: Path, steps: int) -> dict:
    """The whole sumo-platoon loop (members, read, law, statistics, log as configured, apply, step)."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.run import run_scenario

    s = run_scenario(load_scenario(scenario), out, progress=False)
    assert s["status"] == "completed" and s["steps"] == steps, (s["status"], s["steps"], s.get("cause"))
    return {"step_seconds": s["step_seconds"], "step_cpu_seconds": s["loop_cpu_seconds"] / s["steps"],
            "vehicles": s["vehicles"], "trajectory_rows": s["trajectory_rows"], "collisions": s["collisions"]}


def child_paper(scenario: Path, out: Path) -> dict:
    """The paper scenario with the version's default log, detectors off: the run, from the scenario to the summary."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.run import run_scenario

    t0, c0 = time.perf_counter(), time.process_time()
    s = run_scenario(load_scenario(scenario, {"detectors.enabled": False}), out, progress=False)
    return {"wall_seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0, "status": s["status"]}


def child_cacc(scenario: Path, out: Path) -> dict:
    """The same scenario, route file and SUMO options, detectors off, the platoon driven by SUMO's CACC."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.kernel import SumoKernel
    from sumo_platoon.sumo.prepare.command import sumo_command
    from sumo_platoon.sumo.prepare.inputs import prepare

    t0, c0 = time.perf_counter(), time.process_time()
    sc = load_scenario(scenario, {"detectors.enabled": False})
    p = prepare(sc, out)
    p.routes_path.write_text(cacc_routes(p.routes_path, sc.platoon.time_headway, sc.platoon.vehicle_length))
    kernel = SumoKernel("libsumo")
    kernel.start(sumo_command(p))
    end = float(sc.simulation.end)
    while kernel.time() < end - 0.05:
        kernel.step()
    kernel.close()
    return {"wall_seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}


def child_io_run(scenario: Path, out: Path, log: bool = False) -> dict:
    """The paper scenario's whole run at the libsumo I/O floor: prepared and started as ours is, every platoon
    vehicle read (odometer, speed) and set each step, no law, no statistics, no log.

    Each vehicle is set to v_d at its place (one interpolation a step), so that the platoon slows down
    through the zone and stays on the road as long as under the law: SUMO steps as many vehicles.

    ``log``: each step's rows of the trajectory log's 14 columns are also written to Parquet by pyarrow's own
    writer (:class:`_FloorLog`): the floor of the default log, without our log and writer.
    """
    from collections import deque

    import numpy as np

    t0, c0 = time.perf_counter(), time.process_time()
    sc, p, kernel = _started(scenario, out, {"detectors.enabled": False})
    pp = p.platoons[0]
    ids, depart = list(pp.ids), dict(zip(pp.ids, pp.depart_x))
    kernel.take_control(ids)
    v = kernel.hot
    end = float(sc.simulation.end)
    x0 = np.array([depart[i] for i in ids])
    trace = _FloorLog(out / "floor.parquet", ids, pp.config.time_headway, pp.config.vehicle_length) if log else None
    while kernel.time() < end - 0.05 and ids:
        arrived = set(kernel.arrived_ids())
        if arrived:
            ids = [i for i in ids if i not in arrived]
            x0 = np.array([depart[i] for i in ids])
        x = x0 + np.fromiter(map(v.getDistance, ids), float, len(ids))
        y = np.fromiter(map(v.getSpeed, ids), float, len(ids))
        vd = pp.profile(x)
        deque(map(v.setSpeed, ids, vd.tolist()), maxlen=0)
        if trace is not None:
            trace.add(kernel.time(), ids, x, y, vd)   # the ids' codes are kept while the ids are the same
        kernel.step()
    if trace is not None:
        trace.close()
    kernel.close()
    return {"wall_seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}


class _FloorLog:
    """The trajectory log's columns and Parquet settings (snappy, dictionary text, byte-stream-split floats,
    page checksums, row groups of 20,000 rows), from a step's x [m], speed [m/s] and v_d [m/s] with the fewest
    array operations: the floor under ``sumo-platoon``'s default log.

    Arrow arrays are made on the arrays' own buffers, with the trajectory writer's own helpers: ``pa.array`` of a
    numpy array imports pandas first, 0.3-0.4 s of CPU, which ``sumo-platoon`` does not pay either.
    """

    ROWS = 20_000

    def __init__(self, path: Path, ids: list, T: float, length: float):
        import numpy as np
        import pyarrow as pa

        from sumo_platoon.io.trajectories import _arrow_numbers, _arrow_strings

        self.path, self.T, self.length, self.pa, self.np = path, T, length, pa, np
        self.numbers, self.strings = _arrow_numbers, _arrow_strings
        self.code = {i: k for k, i in enumerate(ids)}
        self.names = _arrow_strings(ids)
        self.ids, self.codes = None, None
        self.steps: list = []
        self.rows = 0
        self.writer = None

    def _codes(self, codes, words):
        return self.pa.DictionaryArray.from_arrays(self.numbers(codes), words)

    def add(self, t: float, ids: list, x, y, vd) -> None:
        np = self.np
        n = len(ids)
        gap = np.empty(n)
        gap[0] = np.nan
        gap[1:] = x[:-1] - x[1:] - self.length
        if ids is not self.ids:
            self.ids, self.codes = ids, np.fromiter(map(self.code.__getitem__, ids), np.int32, n)
        self.steps.append((np.full(n, t), self.codes, x, y, vd, gap))
        self.rows += n
        if self.rows >= self.ROWS:
            self.flush()

    def flush(self) -> None:
        if not self.steps:
            return
        np, pa = self.np, self.pa
        t, code, x, y, vd, gap = (np.concatenate(c) for c in zip(*self.steps))
        self.steps, self.rows = [], 0
        n = len(t)
        zeros, num = np.zeros(n, np.int32), self.numbers
        table = pa.table({"time": num(t), "vehicle": self._codes(code, self.names), "index": num(code + 1),
                          "x": num(x), "speed": num(y), "accel": num(np.zeros(n)),
                          "mode": self._codes(zeros, self.strings(["speed", "spacing"])), "e1": num(y - vd),
                          "e2": num(gap - self.T * y), "v_desired": num(vd), "headway": num(gap / np.maximum(y, 0.1)),
                          "gap": num(gap), "edge": self._codes(zeros, self.strings(["zone"])),
                          "lane": num(np.zeros(n, np.int64))})
        if self.writer is None:
            import pyarrow.parquet as pq

            floats = [f.name for f in table.schema if f.type == "double"]
            self.writer = pq.ParquetWriter(self.path, table.schema, use_dictionary=["vehicle", "mode", "edge"],
                                           use_byte_stream_split=floats, write_page_checksum=True)
        self.writer.write_table(table)

    def close(self) -> None:
        self.flush()
        if self.writer is not None:
            self.writer.close()


class _Clock:
    """Wall and CPU time of named stages, summed over their calls."""

    def __init__(self):
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    def time(self, stage: str, call, *args, cpu: bool = True):
        """``call(*args)`` timed as ``stage`` (``cpu=False``: wall time only, for the many calls of the loop:
        reading the CPU clock costs a system call)."""
        c0 = time.process_time() if cpu else 0.0
        t0 = time.perf_counter()
        try:
            return call(*args)
        finally:
            self.wall[stage] = self.wall.get(stage, 0.0) + time.perf_counter() - t0
            if cpu:
                self.cpu[stage] = self.cpu.get(stage, 0.0) + time.process_time() - c0


def _seams():
    """The run's public classes; :class:`Missing` in a version that does not have its three-stage loop."""
    try:
        from sumo_platoon.io.interrupts import SignalNote
        from sumo_platoon.io.transaction import FolderTransaction
        from sumo_platoon.sumo.kernel import messages_to_log_only
        from sumo_platoon.sumo.run import Run
        from sumo_platoon.sumo.run.loop import Loop
    except ImportError as exc:
        raise Missing(f"no {exc.name}") from None
    for owner, name in ((Run, "begin"), (Run, "conclude"), (Loop, "insert"), (Loop, "record"), (Loop, "advance")):
        if not callable(getattr(owner, name, None)):
            raise Missing(f"no {owner.__name__}.{name}")
    return Run, FolderTransaction, SignalNote, messages_to_log_only


def drive(run, clock: _Clock, each_step=None) -> int:
    """The insertion and the loop of a prepared run, as :meth:`Run.execute` drives them, stage by stage; the
    number of vehicle-steps driven.  ``each_step(loop)`` is called before each step."""
    loop = run.loop
    marks = {}

    def enter(phase, detail=""):   # the insertion says when SUMO has loaded (then its first step inserts)
        marks.setdefault("loaded", time.perf_counter())
        run.enter(phase, detail)

    run.enter("insertion")
    t0 = time.perf_counter()
    clock.time("insert", loop.insert, run.cmd, enter)
    clock.wall["insert: SUMO loads"] = marks["loaded"] - t0
    run.enter("loop")
    fleet, vehicle_steps = loop.fleet, 0
    c0 = time.process_time()
    while loop.running:
        if each_step is not None:
            each_step(loop)
        st = clock.time("fleet.step", fleet.step, cpu=False)
        if st is None and loop.traffic is None:
            break
        if st is not None:
            vehicle_steps += st.ids.size
            clock.time("loop.record", loop.record, st, cpu=False)
        if not clock.time("loop.advance", loop.advance, st, cpu=False):
            break
    else:
        loop.settle()
    clock.cpu["loop"] = time.process_time() - c0
    run.end_as("completed", "", "")   # what execute records when the loop ran to its end
    return vehicle_steps


def child_stages(scenario: Path, out: Path, spawned: float) -> dict:
    """A default run in this process, driven through the run's public methods, each stage timed."""
    begun = time.perf_counter() - spawned   # the interpreter's own start, and this file's imports
    t0 = time.perf_counter()
    Run, FolderTransaction, SignalNote, messages_to_log_only = _seams()
    from sumo_platoon.scenario import load_scenario

    clock = _Clock()
    clock.wall["imports"] = time.perf_counter() - t0
    sc = clock.time("scenario", load_scenario, scenario)
    folder = FolderTransaction(out)
    staging = clock.time("folder: lock, staging", folder.begin)
    try:
        run = Run(sc, staging, progress=False, final_dir=folder.target)
        clock.time("prepare", run.begin)
        with messages_to_log_only():
            drive(run, clock)
        with SignalNote() as note:
            summary = clock.time("outputs", run.conclude, note)
        clock.time("commit: fsync, rename", folder.commit)
    finally:
        folder.release()
    return {"interpreter": begun, "wall": clock.wall, "cpu": clock.cpu, "status": summary["status"],
            "total": time.perf_counter() - spawned, "steps": run.loop.steps}


def child_traffic(scenario: Path, out: Path) -> dict:
    """The traffic scenario driven through the run's public methods: CPU per step of the loop."""
    Run, _, SignalNote, messages_to_log_only = _seams()
    from sumo_platoon.scenario import load_scenario

    run = Run(load_scenario(scenario), out, progress=False, hooks=[])
    run.begin()
    clock = _Clock()
    with messages_to_log_only():
        vehicle_steps = drive(run, clock)
    with SignalNote() as note:
        summary = run.conclude(note)
    steps = run.loop.steps
    return {"step_cpu_seconds": clock.cpu["loop"] / steps, "steps": steps, "vehicle_steps": vehicle_steps,
            "automated": summary.get("automation", {}).get("vehicles"), "collisions": summary["collisions"]}


def child_traffic_floor(scenario: Path, out: Path, calls: bool = False) -> dict:
    """The same demand through libsumo alone: each departing vehicle's speed and lane-change modes set as ours
    are (25, 1621), then each step every vehicle's odometer, speed and leader (``getLeader`` within 150 m)
    read and its speed set to v_d at its place; no law, no platoons, no statistics.

    ``calls``: each step also the calls our features make per vehicle: its lane and route ids (lane moves,
    per-route v_d) and, behind a leader, SUMO's safe speed (``getFollowSpeed``, the leader's speed taken from
    this step's reads where it is automated, else read).  That is the floor of the features, not of the task.
    """
    from collections import deque
    from itertools import repeat

    import numpy as np

    sc, p, kernel = _started(scenario, out)
    sim, v, hot = kernel.sumo.simulation, kernel.sumo.vehicle, kernel.hot
    leader = getattr(getattr(kernel.sumo, "_libsumo", None), "vehicle_getLeader", v.getLeader)
    knots_x, knots_v = motorway_profile(sc.profile.ramp_length)
    ids: list[str] = []
    start = {}
    end = float(sc.simulation.end)
    steps = vehicle_steps = 0
    c0 = time.process_time()
    while kernel.time() < end - 0.05:
        arrived = sim.getArrivedIDList()
        if arrived:
            gone = set(arrived)
            ids = [i for i in ids if i not in gone]
        for vid in sim.getDepartedIDList():
            v.setSpeedMode(vid, 25)
            v.setLaneChangeMode(vid, 1621)
            start[vid] = v.getLanePosition(vid)
            ids.append(vid)
        n = len(ids)
        if n:
            x = np.fromiter(map(start.__getitem__, ids), float, n) + np.fromiter(map(hot.getDistance, ids), float, n)
            if calls:
                y = np.fromiter(map(hot.getSpeed, ids), float, n)
                hits = list(map(leader, ids, repeat(150.0, n)))
                deque(map(hot.getLaneID, ids), maxlen=0)
                deque(map(hot.getRouteID, ids), maxlen=0)
                _follow_speeds(hot, ids, y, hits)
            else:
                np.fromiter(map(hot.getSpeed, ids), float, n)
                deque(map(leader, ids, repeat(150.0, n)), maxlen=0)
            deque(map(hot.setSpeed, ids, np.interp(x, knots_x, knots_v).tolist()), maxlen=0)
        vehicle_steps += n
        kernel.step()
        steps += 1
    cpu = time.process_time() - c0
    kernel.close()
    return {"step_cpu_seconds": cpu / steps, "steps": steps, "vehicle_steps": vehicle_steps, "automated": len(start)}


def _follow_speeds(hot, ids, speeds, hits) -> None:
    """SUMO's safe speed of each vehicle with a leader within 150 m (the features' floor in traffic)."""
    from collections import deque
    from itertools import repeat

    known = dict(zip(ids, speeds.tolist()))
    rows = [(i, known[i], gap, lead) for i, (lead, gap) in zip(ids, hits) if lead and gap <= 150.0]
    if rows:
        ego, v, gap, lead = map(list, zip(*rows))
        lead_v = [known[j] if j in known else hot.getSpeed(j) for j in lead]
        deque(map(hot.getFollowSpeed, ego, v, gap, lead_v, repeat(4.5, len(ego)), lead), maxlen=0)


def child_takeover(scenario: Path, out: Path) -> dict:
    """The CPU time of each departure taken over (``Traffic.depart`` with one vehicle) while the vehicles put on
    the road at t = 0 are driven; the loop driven through the run's public methods."""
    Run, _, SignalNote, messages_to_log_only = _seams()
    from sumo_platoon.scenario import load_scenario

    run = Run(load_scenario(scenario), out, progress=False, hooks=[])
    run.begin()
    taken, fleet_sizes = [], []

    def take(loop):
        departed = loop.kernel.departed_ids()
        traffic = loop.traffic
        if len(departed) == 1 and traffic.n:   # a newcomer: the fleet's own step then finds it taken over
            _evict_caches()
            c0 = time.process_time()
            traffic.depart(loop.kernel.time(), departed)
            taken.append(time.process_time() - c0)
            fleet_sizes.append(traffic.n)

    with messages_to_log_only():
        drive(run, _Clock(), take)
    with SignalNote() as note:
        summary = run.conclude(note)
    return {"takeover_cpu_seconds": taken, "fleet": fleet_sizes, "status": summary["status"]}


_EVICT: list = []


def _evict_caches() -> None:
    """Read 64 MiB: whatever the CPU's caches held is gone, so that a take-over starts as cold with 100 vehicles
    on the road as with 5000 (SUMO's step over thousands of vehicles would leave them cold only there)."""
    import numpy as np

    if not _EVICT:
        _EVICT.append(np.ones(8 << 20))
    _EVICT[0].sum()


def child_takeover_floor(scenario: Path, out: Path) -> dict:
    """The same road through libsumo alone: every vehicle read (odometer, speed, leader) and set each step, and
    each newcomer taken over by the libsumo calls a take-over of ours makes (its vType copied and set, its route,
    lane, place and length read, its tau, minGap and speed factor set, its modes set), those calls timed."""
    from collections import deque
    from itertools import repeat

    sc, p, kernel = _started(scenario, out)
    sim, v, hot = kernel.sumo.simulation, kernel.sumo.vehicle, kernel.sumo.vehicletype
    taken, fleet_sizes = [], []
    ids: list[str] = []
    copied = set()
    end = float(sc.simulation.end)
    while kernel.time() < end - 0.05:
        departed = sim.getDepartedIDList()
        for vid in departed:
            if len(departed) == 1 and ids:
                _evict_caches()
            c0 = time.process_time()
            own = v.getTypeID(vid)
            if own not in copied:
                hot.copy(own, f"{own}@auto")
                copied.add(own)
            v.setType(vid, f"{own}@auto")
            v.getRoute(vid), v.getLaneID(vid), v.getLanePosition(vid), v.getRouteIndex(vid), v.getDistance(vid)
            v.getLength(vid), v.getRouteID(vid)
            v.setTau(vid, 0.1), v.setMinGap(vid, 2.0), v.setSpeedFactor(vid, 1.15)
            v.setSpeedMode(vid, 25), v.setLaneChangeMode(vid, 1621)
            if len(departed) == 1 and ids:
                taken.append(time.process_time() - c0)
                fleet_sizes.append(len(ids) + 1)
            ids.append(vid)
        n = len(ids)
        deque(map(v.getDistance, ids), maxlen=0)
        deque(map(v.getSpeed, ids), maxlen=0)
        deque(map(v.getLeader, ids, repeat(150.0, n)), maxlen=0)
        deque(map(v.setSpeed, ids, repeat(20.0, n)), maxlen=0)
        kernel.step()
    kernel.close()
    return {"takeover_cpu_seconds": taken, "fleet": fleet_sizes}


def child_group(pool: Path, kind: str, size: int, steps: int) -> dict:
    """A platoon of ``size`` attached with ``attach_platoon``, stepped ``steps`` times; ``kind`` "changing": after
    each step its leader is released and the next vehicle behind its tail joins.  CPU per step of the group
    (its step and its changes) and of the whole loop (SUMO's step too)."""
    import libsumo

    from sumo_platoon import attach_platoon
    from sumo_platoon.sumo.prepare.network import sumo_binary

    spec = json.loads(pool.read_text())
    libsumo.start([sumo_binary("sumo"), "-n", spec["net"], "-r", spec["routes"], "--step-length", "0.1",
                   "--no-step-log", "true", "--no-warnings", "true"])
    libsumo.simulationStep()
    ids = spec["ids"]
    group = attach_platoon(libsumo, ids[:size], time_headway=1.0)
    if kind == "changing" and not (callable(getattr(group, "join", None)) and callable(getattr(group, "release", None))):
        raise Missing("no AttachedPlatoon.join, .release")
    following = size
    spent = 0.0
    c0 = time.process_time()
    for _ in range(steps):
        g0 = time.process_time()
        group.step()
        if kind == "changing":
            group.release([group.members[0]])
            group.join(ids[following])
            following += 1
        spent += time.process_time() - g0
        libsumo.simulationStep()
    total = time.process_time() - c0
    members = len(group.members)
    libsumo.close()
    return {"group_cpu_seconds": spent / steps, "step_cpu_seconds": total / steps, "members": members}


def child_setup(scenario: Path, out: Path) -> dict:
    """The set-up of a run, split: ours before SUMO starts, SUMO loading, SUMO's first step with the take-over."""
    Run, *_ = _seams()
    from sumo_platoon.scenario import load_scenario

    run = Run(load_scenario(scenario), out, progress=False, hooks=[])
    t0 = time.perf_counter()
    run.begin()
    t1 = time.perf_counter()
    marks = {}
    run.loop.insert(run.cmd, lambda phase, detail="": marks.setdefault("loaded", time.perf_counter()))
    t2 = time.perf_counter()
    run.fleet.attach()   # the take-over once more (the same modes again): what the insertion's took
    ours_after = time.perf_counter() - t2
    run.kernel.close()
    return {"ours_before": t1 - t0, "sumo_load": marks["loaded"] - t1,
            "sumo_insert": t2 - marks["loaded"] - ours_after, "ours_after": ours_after,
            "vehicles": sum(len(pp.ids) for pp in run.p.platoons)}


def child_memory_floor(run_dir: Path, out: Path) -> dict:
    """What any process pays that drives SUMO through libsumo and writes Parquet: numpy, libsumo and
    pyarrow imported, SUMO running a run folder's own command line with every platoon vehicle read and
    commanded each step, and one Parquet row group written."""
    from collections import deque

    import libsumo
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    cmd = shlex.split((run_dir / "sumo_command.txt").read_text())
    cmd = [a.replace(str(run_dir), str(out)) if "output" in prev or prev == "--log" else a
           for prev, a in zip([""] + cmd[:-1], cmd)]
    out.mkdir(parents=True, exist_ok=True)
    libsumo.start(cmd)
    libsumo.simulationStep()
    ids = list(libsumo.vehicle.getIDList())
    for i in ids:
        libsumo.vehicle.setSpeedMode(i, 0)
    end = libsumo.simulation.getEndTime()
    while libsumo.simulation.getTime() < end - 0.05 and ids:
        arrived = set(libsumo.simulation.getArrivedIDList())
        ids = [i for i in ids if i not in arrived] if arrived else ids
        speed = np.fromiter(map(libsumo.vehicle.getSpeed, ids), float, len(ids))
        np.fromiter(map(libsumo.vehicle.getDistance, ids), float, len(ids))
        deque(map(libsumo.vehicle.setSpeed, ids, speed.tolist()), maxlen=0)
        libsumo.simulationStep()
    libsumo.close()
    rows = 50_000   # numbers straight from their buffer: pa.array() would import pandas
    column = np.arange(rows, dtype=float)
    table = pa.Table.from_arrays([pa.Array.from_buffers(pa.float64(), rows, [None, pa.py_buffer(column)])] * 12,
                                 names=[f"c{k}" for k in range(12)])
    pq.write_table(table, out / "floor.parquet")
    return {}


CHILDREN = {"bare": child_bare, "floor": child_floor, "controlled": child_controlled, "paper": child_paper,
            "cacc": child_cacc, "iorun": child_io_run,
            "iorunlog": functools.partial(child_io_run, log=True), "stages": child_stages, "traffic": child_traffic,
            "trafficfloor": child_traffic_floor, "trafficcalls": functools.partial(child_traffic_floor, calls=True),
            "takeover": child_takeover,
            "takeoverfloor": child_takeover_floor, "group": child_group,
            "setup": child_setup, "memfloor": child_memory_floor}


def child_main(kind: str, args: list[str]) -> None:
    spawned = float(os.environ.get("BENCH_SPAWNED", "nan"))
    paths = [Path(a) if i < 1 or (i == 1 and kind != "group") else a for i, a in enumerate(args)]
    extra = [int(a) if isinstance(a, str) and a.isdigit() else a for a in paths]
    try:
        res = CHILDREN[kind](*(extra + ([spawned] if kind == "stages" else [])))
    except Missing as exc:
        res = {"missing": str(exc)}
    except ModuleNotFoundError as exc:   # a version from before that module: the part is not measured for it
        if not (exc.name or "").startswith("sumo_platoon"):
            raise
        res = {"missing": f"no {exc.name}"}
    # the process's peak resident memory, libsumo included (kB on Linux)
    res["max_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps(res))



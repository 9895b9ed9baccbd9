"""Benchmark of sumo-platoon against SUMO itself and against an earlier version, as ratios measured in one run.

    python tools/bench.py [--quick] [--baseline REV] [--repeat N] [--only PARTS] [--markdown docs/performance.md]

Each part measures one goal of issues 21 and 22 (``--only`` takes a comma-separated list):

- ``whole``      the default ``sumo-platoon run scenarios/workzone.toml`` as a whole process, wall and CPU time,
                 against plain ``sumo`` on the run's own command line with SUMO's CACC (tau = T) and
                 ``--fcd-output``; the run folder's size and the peak memory come from the same runs;
- ``breakdown``  where the whole process's wall time beyond its CPU time goes: the scheduler's record of every
                 process of the run (``perf sched``: on a CPU, waiting for one, blocked), and the system calls
                 that block (``strace``: fsyncs, netconvert, the supervised fork, the waits for them);
- ``stages``     where the time of a default run goes, driven through the run's public methods
                 (``Run.begin``, ``Loop.insert``, ``Fleet.step``, ``Loop.record``, ``Loop.advance``,
                 ``Run.conclude``, the folder's commit);
- ``step``       the controlled step for N = 1000 vehicles, no log, against the libsumo I/O floor (read odometer
                 and speed, set speed, every vehicle, no law) and bare SUMO, CPU time per step;
- ``logged``     the paper scenario with the default log (detectors off) against its own libsumo I/O floor (the
                 same run reading and setting every vehicle, no law, no log) and SUMO's CACC;
- ``membership`` a platoon attached with ``attach_platoon`` whose membership changes every step (its leader
                 released, a vehicle joined at its tail) against the same platoon with fixed members, CPU per step;
- ``traffic``    issue 22: an hour of motorway demand, every vehicle automated (``[automation] share = 1``, no
                 log), per step against a loop that reads the same vehicles' odometer, speed and leader and sets
                 their speed;
- ``takeover``   the CPU time of taking one vehicle over (``Traffic.depart``) with 100, 1000 and 5000 automated
                 vehicles driving;
- ``startup``    a one-step run, whole process, against SUMO's own one-step run;
- ``memory``     peak memory of 5000 vehicles over 900 steps with the default log;
- ``many``       (not in the default list) 100 platoons of 50 with SUMO's own traffic, against the I/O floor;
- ``sweep``      (not in the default list) a 16-case sweep, 2 workers against 1.

Each measurement runs in a fresh child process (one libsumo per process), the kinds compared are
interleaved (a slow phase of the machine hits all of them), and every ratio is the median of the
ratios of each repetition's pair, with their smallest and largest.  The bench uses the package's
public classes and functions only (it patches nothing).  ``--baseline REV`` (default ``main``)
measures the package of that git revision beside the working tree's in the same run ("before" and
"after"); a part whose public methods that revision does not have is measured for the working tree
alone, and says so.  ``--baseline none`` skips it.  ``--markdown FILE`` writes the tables between the
``bench`` markers of FILE.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORKZONE = ROOT / "scenarios" / "workzone.toml"
MARK_BEGIN, MARK_END = "<!-- bench:begin -->", "<!-- bench:end -->"


# --- scenarios ------------------------------------------------------------------------------------
def long_platoon(folder: Path, n: int, steps: int, full_log: bool) -> Path:
    """A one-lane road with a 20 -> 10 m/s drop, long enough for n vehicles at T = 1 s on the target curve."""
    leader = 20.0 * n + 100.0
    up = leader + 800.0   # the 500 m ramp starts 300 m ahead of the leader
    (folder / "road.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{up}" y="0"/>'
                                         f'<node id="c" x="{up + 3000}" y="0"/><node id="d" x="{up + 4000}" y="0"/>'
                                         '</nodes>\n')
    (folder / "road.edg.xml").write_text('<edges><edge id="up" from="a" to="b" numLanes="1" speed="20"/>'
                                         '<edge id="zone" from="b" to="c" numLanes="1" speed="10"/>'
                                         '<edge id="down" from="c" to="d" numLanes="1" speed="20"/></edges>\n')
    log = "" if full_log else "vehicles = []\n"
    path = folder / f"platoon{n}_{steps}{'_logged' if full_log else ''}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {(steps + 1) * 0.1:.1f}
[network]
nodes = "road.nod.xml"
edges = "road.edg.xml"
[route]
edges = ["up", "zone", "down"]
[platoon]
vehicles = {n}
time_headway = 1.0
leader_position = {leader}
[profile]
ramp_length = 500.0
[detectors]
enabled = false
[output]
{log}""")
    return path


def many_platoons(folder: Path, steps: int, platoons: int = 100, size: int = 50, lanes: int = 4,
                  background: int = 500) -> Path:
    """``platoons`` platoons of ``size`` on ``lanes`` lanes of a straight road (netconvert builds it), and
    ``background`` vehicles of SUMO's own on one more lane, spread along the road at t = 0."""
    per_lane = -(-platoons // lanes)
    stride = size * 20.0 + 100.0   # a platoon at T = 1 s and 20 m/s, and 100 m to the next one
    length = per_lane * stride + 1000.0
    (folder / "road.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>'
                                         f'<node id="c" x="{length + 2000}" y="0"/></nodes>\n')
    (folder / "road.edg.xml").write_text(f'<edges><edge id="road" from="a" to="b" numLanes="{lanes + 1}" '
                                         f'speed="20"/><edge id="down" from="b" to="c" numLanes="{lanes + 1}" '
                                         'speed="20"/></edges>\n')
    gap = length / (background + 1)
    rows = ['<vType id="bg" length="5" minGap="2.5" speedFactor="1.2" speedDev="0" lcStrategic="-1" '
            'lcSpeedGain="0" lcKeepRight="0" lcCooperative="0"/>', '<route id="bg_route" edges="road down"/>']
    rows += [f'<vehicle id="bg.{k}" type="bg" route="bg_route" depart="0" departLane="{lanes}" '
             f'departPos="{(k + 1) * gap:.1f}" departSpeed="20"/>' for k in range(background)]
    (folder / "background.rou.xml").write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    text = [f"[simulation]\nstep_length = 0.1\nend = {(steps + 1) * 0.1:.1f}\n",
            '[network]\nnodes = "road.nod.xml"\nedges = "road.edg.xml"\n', '[route]\nedges = ["road", "down"]\n',
            '[traffic]\nroutes = ["background.rou.xml"]\n', "[detectors]\nenabled = false\n",
            "[output]\nvehicles = []\n"]
    for j in range(platoons):
        text.append(f'[[platoons]]\nid = "p{j}"\nvehicles = {size}\ntime_headway = 1.0\n'
                    f'leader_position = {length - 500.0 - (j // lanes) * stride:.1f}\nlane = {j % lanes}\n')
    path = folder / f"many_{steps}.toml"
    path.write_text("\n".join(text))
    return path


def sliding_pool(folder: Path, size: int, steps: int) -> Path:
    """A one-lane 20 m/s road with ``size + steps + 1`` vehicles on the target curve (T = 1 s): room for a platoon
    of ``size`` whose leader leaves and whose tail takes one more vehicle, every step.  Writes the network, the
    route file and ``pool.json`` (their paths and the vehicles' ids, leader first) with the working tree's
    public functions."""
    from sumo_platoon import write_platoon_routes
    from sumo_platoon.sumo.prepare.network import build_network

    n = size + steps + 1
    length = 20.0 * n + 2000.0
    (folder / "pool.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>'
                                         f'<node id="c" x="{length + 5000}" y="0"/></nodes>\n')
    (folder / "pool.edg.xml").write_text('<edges><edge id="road" from="a" to="b" numLanes="1" speed="20"/>'
                                         '<edge id="down" from="b" to="c" numLanes="1" speed="20"/></edges>\n')
    net = build_network(folder / "pool.nod.xml", folder / "pool.edg.xml", folder / "pool.net.xml")
    routes = folder / "pool.rou.xml"
    ids = write_platoon_routes(routes, net, ["road", "down"], n, 1.0, 20.0 * n + 100.0)
    path = folder / "pool.json"
    path.write_text(json.dumps({"net": str(net), "routes": str(routes), "ids": ids}))
    return path


#: The motorway of the traffic part: (edge, length [m], limit [m/s]), three lanes each.
MOTORWAY = (("approach", 3000.0, 33.33), ("zone", 1000.0, 22.22), ("exit", 1000.0, 33.33))


def motorway_hour(folder: Path, seconds: float, per_hour: float, share: float = 1.0) -> Path:
    """``seconds`` of motorway demand (``per_hour`` cars an hour, random departures) on a 5 km three-lane road
    with a 1 km zone at 80 km/h; ``share`` of them automated (``[automation]``), no log, no detectors."""
    x, nodes, edges = 0.0, ['<node id="n0" x="0" y="0"/>'], []
    for k, (edge, length, limit) in enumerate(MOTORWAY):
        x += length
        nodes.append(f'<node id="n{k + 1}" x="{x:.0f}" y="0"/>')
        edges.append(f'<edge id="{edge}" from="n{k}" to="n{k + 1}" numLanes="3" speed="{limit}"/>')
    (folder / "motorway.nod.xml").write_text("<nodes>" + "".join(nodes) + "</nodes>\n")
    (folder / "motorway.edg.xml").write_text("<edges>" + "".join(edges) + "</edges>\n")
    route = " ".join(e for e, _, _ in MOTORWAY)
    (folder / "demand.rou.xml").write_text(
        '<routes>\n  <vType id="car" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1"/>\n'
        f'  <route id="through" edges="{route}"/>\n'
        f'  <flow id="cars" type="car" route="through" begin="0" end="{seconds:g}" '
        f'period="exp({per_hour / 3600:.6f})" departLane="best" departSpeed="desired"/>\n</routes>\n')
    path = folder / f"motorway_{seconds:g}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {seconds:.1f}
seed = 7
[network]
nodes = "motorway.nod.xml"
edges = "motorway.edg.xml"
[route]
edges = {json.dumps([e for e, _, _ in MOTORWAY])}
[traffic]
routes = ["demand.rou.xml"]
[automation]
share = {share}
seed = 1
log = false
[profile]
ramp_length = 500.0
[detectors]
enabled = false
[output]
vehicles = []
""")
    return path


def motorway_profile(ramp: float = 500.0) -> tuple[list, list]:
    """v_d's knots along :data:`MOTORWAY`: each limit, with a ramp of ``ramp`` [m] on the faster side of a change."""
    xs, vs, x = [0.0], [MOTORWAY[0][2]], 0.0
    for (_, length, limit), (_, _, after) in zip(MOTORWAY, MOTORWAY[1:]):
        x += length
        if after < limit:   # slowing down: the ramp ends where the slower edge starts
            xs += [x - ramp, x]
        else:               # speeding up: it starts there
            xs += [x, x + ramp]
        vs += [limit, after]
    total = sum(length for _, length, _ in MOTORWAY)
    return xs + [total + 1000.0], vs + [MOTORWAY[-1][2]]


def takeover_road(folder: Path, present: int, newcomers: int) -> Path:
    """``present`` cars spread over four lanes of a long 20 m/s road at t = 0, and ``newcomers`` more that depart
    on a fifth lane, one every 0.5 s from t = 1 s; every one automated (``[automation] share = 1``), no log."""
    per_lane = -(-present // 4)
    length = per_lane * 40.0 + 2000.0
    (folder / "road.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>'
                                         f'<node id="c" x="{length + 2000}" y="0"/></nodes>\n')
    (folder / "road.edg.xml").write_text('<edges><edge id="road" from="a" to="b" numLanes="5" speed="20"/>'
                                         '<edge id="down" from="b" to="c" numLanes="5" speed="20"/></edges>\n')
    rows = ['<vType id="car" length="5" minGap="2.5" sigma="0" speedDev="0" lcStrategic="-1" lcSpeedGain="0" '
            'lcKeepRight="0" lcCooperative="0"/>', '<route id="r" edges="road down"/>']
    rows += [f'<vehicle id="on.{k}" type="car" route="r" depart="0" departLane="{k % 4}" '
             f'departPos="{length - 500.0 - (k // 4) * 40.0:.1f}" departSpeed="20"/>' for k in range(present)]
    rows += [f'<vehicle id="new.{k}" type="car" route="r" depart="{1.0 + 0.5 * k:.1f}" departLane="4" '
             'departPos="0" departSpeed="20"/>' for k in range(newcomers)]
    (folder / "road.rou.xml").write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    path = folder / f"takeover_{present}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {1.0 + 0.5 * newcomers + 0.5:.1f}
[network]
nodes = "road.nod.xml"
edges = "road.edg.xml"
[route]
edges = ["road", "down"]
[traffic]
routes = ["road.rou.xml"]
[automation]
share = 1.0
log = false
[detectors]
enabled = false
[output]
vehicles = []
""")
    return path


def cacc_routes(routes: Path, time_headway: float, length: float) -> str:
    """The route file with the platoon's vType replaced by SUMO's CACC at tau = T."""
    cacc = (f'<vType id="platoon_type" carFollowModel="CACC" tau="{time_headway}" length="{length}" minGap="0" '
            'accel="2.6" decel="4.5" emergencyDecel="9" speedFactor="1" speedDev="0" sigma="0"/>')
    return re.sub(r"<vType [^>]*/>", cacc, routes.read_text(), count=1)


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


def child_io_run(scenario: Path, out: Path) -> dict:
    """The paper scenario's whole run at the libsumo I/O floor: prepared and started as ours is, every platoon
    vehicle read (odometer, speed) and set each step, no law, no statistics, no log.

    Each vehicle is set to v_d at its place (one interpolation a step), so that the platoon slows down
    through the zone and stays on the road as long as under the law: SUMO steps as many vehicles.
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
    while kernel.time() < end - 0.05 and ids:
        arrived = set(kernel.arrived_ids())
        if arrived:
            ids = [i for i in ids if i not in arrived]
            x0 = np.array([depart[i] for i in ids])
        x = x0 + np.fromiter(map(v.getDistance, ids), float, len(ids))
        np.fromiter(map(v.getSpeed, ids), float, len(ids))
        deque(map(v.setSpeed, ids, pp.profile(x).tolist()), maxlen=0)
        kernel.step()
    kernel.close()
    return {"wall_seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}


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


def child_traffic_floor(scenario: Path, out: Path) -> dict:
    """The same demand through libsumo alone: each departing vehicle's speed and lane-change modes set as ours
    are (25, 1621), then each step every vehicle's odometer, speed and leader (``getLeader`` within 150 m)
    read and its speed set to v_d at its place; no law, no platoons, no statistics."""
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
            np.fromiter(map(hot.getSpeed, ids), float, n)
            deque(map(leader, ids, repeat(150.0, n)), maxlen=0)
            deque(map(hot.setSpeed, ids, np.interp(x, knots_x, knots_v).tolist()), maxlen=0)
        vehicle_steps += n
        kernel.step()
        steps += 1
    cpu = time.process_time() - c0
    kernel.close()
    return {"step_cpu_seconds": cpu / steps, "steps": steps, "vehicle_steps": vehicle_steps, "automated": len(start)}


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
            "cacc": child_cacc, "iorun": child_io_run, "stages": child_stages, "traffic": child_traffic,
            "trafficfloor": child_traffic_floor, "takeover": child_takeover,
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


# --- the parent: versions, processes, figures ------------------------------------------------------
class Version:
    """A version of the package: the working tree ("after") or a git revision extracted to a folder ("before")."""

    def __init__(self, name: str, path: Path, revision: str):
        self.name, self.path, self.revision = name, path, revision

    def env(self, **extra) -> dict:
        # the version's package comes first on the import path (before the installed working tree)
        return dict(os.environ, PYTHONPATH=str(self.path), **extra)


def baseline_version(revision: str, work: Path) -> Version | None:
    """The package of ``revision`` (``git archive``) in ``work``; None for ``none``."""
    if revision.lower() == "none":
        return None
    commit = subprocess.run(["git", "rev-parse", "--short", revision], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.strip()
    path = work / f"baseline-{commit}"
    path.mkdir()
    archive = subprocess.run(["git", "archive", commit], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(path)], input=archive, check=True)
    return Version("before", path, f"{revision} ({commit})")


def current_version() -> Version:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    return Version("after", ROOT, f"working tree ({commit}{', modified' if dirty else ''})")


def process(cmd: list, env=None, cwd=None) -> dict:
    """Run a command to its end: wall time, CPU time (user + system, its children included), peak RSS [MiB]."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=cwd)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        code = os.waitstatus_to_exitcode(status)
        if code not in (0, 1):
            err.seek(0)
            raise RuntimeError(f"{shlex.join(map(str, cmd))} failed ({code}):\n{err.read().decode()[-2000:]}")
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime, "rss_mib": usage.ru_maxrss / 1024, "code": code}


def child(kind: str, *args, version: Version) -> dict:
    """One measurement in a fresh process with ``version``'s package; its result and its peak RSS."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "_child", kind, *map(str, args)]
    spawned = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=version.path,
                          env=version.env(BENCH_SPAWNED=repr(spawned)))
    if proc.returncode != 0:
        raise RuntimeError(f"bench child {kind} ({version.name}) failed:\n{proc.stderr[-3000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def run_command(version: Version, scenario: Path, out: Path, *extra) -> list:
    return [sys.executable, "-m", "sumo_platoon", "run", str(scenario), "--out", str(out), "--no-progress", *extra]


def folder_mib(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 2 ** 20


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def machine() -> str:
    cpu = "unknown CPU"
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def spread(values) -> tuple[float, float, float]:
    """Median, smallest and largest of a list of figures."""
    values = [v for v in values if v == v]
    return statistics.median(values), min(values), max(values)


def ratios(a, b) -> list[float]:
    """The ratio of each repetition's pair (the kinds of one repetition ran next to each other)."""
    return [x / y for x, y in zip(a, b)]


def fmt(values, digits: int = 3, unit: str = "") -> str:
    m, lo, hi = spread(values)
    if len(values) == 1:
        return f"{m:.{digits}f}{unit}"
    return f"{m:.{digits}f}{unit} [{lo:.{digits}f}-{hi:.{digits}f}]"


class Report:
    """The figures of one bench run: printed as they come, and kept for the summary, JSON and markdown."""

    def __init__(self):
        self.sections: list[tuple[str, list[str], list[list[str]], str]] = []
        self.goals: list[list[str]] = []
        self.data: dict = {}

    def table(self, title: str, head: list[str], rows: list[list[str]], note: str = "") -> None:
        self.sections.append((title, head, rows, note))
        print(f"\n{title}")
        widths = [max(len(str(r[k])) for r in [head, *rows]) for k in range(len(head))]
        for r in [head, *rows]:
            print("  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
        if note:
            print("  " + note)
        sys.stdout.flush()

    def goal(self, name: str, target: str, before: str, after: str, met: bool | None) -> None:
        self.goals.append([name, target, before, after, "-" if met is None else ("met" if met else "NOT met")])

    def ratio_goal(self, name: str, limit: float, after: list, before: list | None = None) -> None:
        """A goal on a ratio: met when the median of the working tree's ratios is at most ``limit``."""
        self.goal(name, f"<= {limit:g}", fmt(before) if before else "-", fmt(after), spread(after)[0] <= limit)

    def markdown(self, header: list[str]) -> str:
        out = header + ["", "### Goals", "", _md_table(["goal", "target", "before", "after", ""], self.goals)]
        for title, head, rows, note in self.sections:
            out += ["", f"### {title}", "", _md_table(head, rows)]
            if note:
                out += ["", note]
        return "\n".join(out) + "\n"


def _md_table(head, rows) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def measured(kinds: list, repeat: int, measure) -> dict:
    """``measure(kind, r)`` for every kind, repetition after repetition (interleaved); each kind's results.

    A version that lacks the part's public methods (its result says ``missing``) is left out from then on.
    """
    out: dict = {k: [] for k in kinds}
    missing: dict = {}
    for r in range(repeat):
        for k in kinds:
            if k in missing:
                continue
            res = measure(k, r)
            if "missing" in res:
                missing[k] = res["missing"]
                del out[k]
            else:
                out[k].append(res)
    out["missing"] = missing
    return out


def missing_note(res: dict, versions: list) -> str:
    """The note of a part that a version could not be measured for."""
    # a kind is a version's name, or its name and what it measures ("before changing")
    missing = {k.split()[0]: why for k, why in res["missing"].items()}
    return "".join(f"  The {k} version ({next(v.revision for v in versions if v.name == k)}) is not measured here: "
                   f"it has {why}." for k, why in missing.items())


def of(results: list, key: str) -> list:
    return [r[key] for r in results]


def version_named(versions: list, name: str):
    return next((v for v in versions if v.name == name), versions[0])


# --- the parts -------------------------------------------------------------------------------------
def sumo_reference(run_dir: Path, folder: Path, *, cacc: bool, fcd: bool, end: float | None = None) -> list:
    """Plain ``sumo`` with a run folder's own command line, its files copied to ``folder``: the platoon
    driven by SUMO's CACC (tau = T) if ``cacc``, SUMO writing every vehicle's state if ``fcd``."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("network.net.xml", "detectors.add.xml", "platoon.rou.xml"):
        if (run_dir / name).is_file():
            shutil.copy(run_dir / name, folder / name)
    if cacc:
        platoon = json.loads((run_dir / "scenario.json").read_text())["platoons"][0]
        (folder / "platoon.rou.xml").write_text(cacc_routes(run_dir / "platoon.rou.xml", platoon["time_headway"],
                                                            platoon["vehicle_length"]))
    cmd = [a.replace(str(run_dir), str(folder)) for a in shlex.split((run_dir / "sumo_command.txt").read_text())]
    if end is not None:
        cmd[cmd.index("--end") + 1] = repr(end)
    return cmd + (["--fcd-output", str(folder / "fcd.xml")] if fcd else [])


def part_whole(rep: Report, versions: list, work: Path, repeat: int) -> Path:
    """The default run as a whole process against plain SUMO; folder size and peak memory from the same runs."""
    after = versions[0]
    ref = work / "whole-reference"
    process(run_command(after, WORKZONE, ref), env=after.env(), cwd=after.path)
    sumo_cmd = sumo_reference(ref, work / "whole-sumo", cacc=True, fcd=True)
    figures = {v.name: {"wall": [], "cpu": [], "rss": [], "size": []} for v in versions}
    figures["sumo"] = {"wall": [], "cpu": [], "rss": [], "size": []}
    files = {}
    for r in range(repeat):
        for v in versions:
            out = work / f"whole-{v.name}"
            shutil.rmtree(out, ignore_errors=True)
            m = process(run_command(v, WORKZONE, out), env=v.env(), cwd=v.path)
            f = figures[v.name]
            f["wall"].append(m["wall"]), f["cpu"].append(m["cpu"]), f["rss"].append(m["rss_mib"])
            f["size"].append(folder_mib(out) * 2 ** 20 / 1e6)
            files[v.name] = sorted(((p.stat().st_size / 1e6, p.name) for p in out.iterdir()), reverse=True)[:3]
        m = process(sumo_cmd)
        for k, key in (("wall", "wall"), ("cpu", "cpu"), ("rss", "rss_mib")):
            figures["sumo"][k].append(m[key])
        figures["sumo"]["size"].append(folder_mib(work / "whole-sumo") * 2 ** 20 / 1e6)
    rows = []
    for name, f in figures.items():
        label = {"sumo": "plain sumo, CACC + --fcd-output"}.get(name, f"sumo-platoon run ({name})")
        rows.append([label, fmt(f["wall"], 2), fmt(f["cpu"], 2), fmt(f["rss"], 0), fmt(f["size"], 1),
                     fmt(ratios(f["wall"], figures["sumo"]["wall"])) if name != "sumo" else "1",
                     fmt(ratios(f["cpu"], figures["sumo"]["cpu"])) if name != "sumo" else "1",
                     "; ".join(f"{n} {s:.1f}" for s, n in files.get(name, []))])
    rep.table(f"Whole process: scenarios/workzone.toml, default run, median of {repeat} [min-max]",
              ["process", "wall [s]", "CPU [s]", "peak RSS [MiB]", "folder [MB]", "wall / sumo", "CPU / sumo",
               "largest files [MB]"],
              rows, "plain sumo runs the run folder's own command line (network, routes, detectors, outputs) "
                    "with the platoon's vType replaced by SUMO's CACC (tau = T) and --fcd-output added.  CPU is "
                    "user + system time of the process and its children (netconvert).  Wall time includes the "
                    "waits for a CPU that the machine's other load causes.")
    rep.data["whole"] = figures
    a, b = figures["after"], figures.get("before")
    sumo = figures["sumo"]
    rep.ratio_goal("whole process / plain sumo (wall)", 1.0, ratios(a["wall"], sumo["wall"]),
                   ratios(b["wall"], sumo["wall"]) if b else None)
    rep.ratio_goal("whole process / plain sumo (CPU)", 1.0, ratios(a["cpu"], sumo["cpu"]),
                   ratios(b["cpu"], sumo["cpu"]) if b else None)
    rep.goal("run folder [MB]", "<= 25", fmt(b["size"], 1) if b else "-", fmt(a["size"], 1),
             spread(a["size"])[0] <= 25)
    rep.goal("peak RSS, paper scenario [MiB]", "<= 150", fmt(b["rss"], 0) if b else "-", fmt(a["rss"], 0),
             spread(a["rss"])[0] <= 150)
    return ref


# --- where the wall time goes: the scheduler's and the system calls' record of one run -------------
def _perf_sched(cmd: list, work: Path, env=None, cwd=None) -> dict | None:
    """``cmd`` run once while ``perf sched record`` records the machine's scheduler: for each process of the
    command (the command and what it forks) and each of their threads, the seconds on a CPU, waiting for one
    (runnable: preempted, or woken and not yet running), blocked on the disk, and asleep (a child, a pipe, a
    timer)."""
    if shutil.which("perf") is None:
        return None
    data = work / "sched.data"
    rec = subprocess.Popen(["perf", "sched", "record", "-a", "-o", str(data)], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    time.sleep(1.0)   # perf is recording
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=cwd)
    proc.wait()
    wall = time.perf_counter() - t0
    rec.send_signal(signal.SIGINT)
    rec.wait()
    if not data.is_file():
        return None
    forks = subprocess.run(["perf", "script", "-i", str(data), "-F", "event,trace"], capture_output=True,
                           text=True).stdout
    tree = {proc.pid}
    for m in re.finditer(r"sched_process_fork:.*?pid=(\d+).*?child_pid=(\d+)", forks):
        if int(m.group(1)) in tree:
            tree.add(int(m.group(2)))
    hist = subprocess.run(["perf", "sched", "timehist", "-i", str(data), "--state"], capture_output=True,
                          text=True).stdout
    data.unlink(missing_ok=True)
    return {"wall": wall, "processes": _sched_figures(hist, tree, proc.pid)}


def _sched_figures(hist: str, tree: set, root: int) -> dict:
    """Per process and thread of ``tree`` (``perf sched timehist --state`` lines): seconds on a CPU, runnable,
    blocked on the disk, asleep.  A line's wait is the time since the task last left a CPU, in the state it left
    in (R: preempted, D: the disk, S: asleep)."""
    line_re = re.compile(r"\s*[\d.]+\s+\[\d+\]\s+(.+?)\[(\d+)(?:/(\d+))?\]\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)"
                         r"\s+(\S+)")
    lines = []
    for line in hist.splitlines():
        m = line_re.match(line)
        if m and (int(m.group(3) or m.group(2)) in tree or int(m.group(2)) in tree):
            lines.append(m)
    names = {}   # pid -> what the process is
    for m in lines:
        tid, pid, name = int(m.group(2)), int(m.group(3) or m.group(2)), m.group(1).strip()
        if tid == pid:
            names[pid] = "main" if pid == root else "the supervised fork" if name.startswith("python") else name
    per: dict = {}
    left: dict = {}   # tid -> the state it last left a CPU in
    for m in lines:
        tid, pid, name = int(m.group(2)), int(m.group(3) or m.group(2)), m.group(1).strip()
        wait, delay, run = (float(m.group(k)) / 1e3 for k in (4, 5, 6))
        who = names.get(pid, name)
        key = who if tid == pid else f"{who}: thread {name}"
        figures = per.setdefault(key, {"cpu": 0.0, "runnable": 0.0, "disk": 0.0, "asleep": 0.0})
        before = left.get(tid, "S")
        figures["cpu"] += run
        figures["runnable"] += delay + (wait if before.startswith("R") else 0.0)
        figures["disk"] += wait if before.startswith("D") else 0.0
        figures["asleep"] += wait if not before.startswith(("R", "D")) else 0.0
        left[tid] = m.group(7)
    return per


def _strace(cmd: list, work: Path, env=None, cwd=None) -> dict | None:
    """``cmd`` run once under ``strace`` (only the calls below are stopped at): the fsyncs, the process
    lifetimes (netconvert, the supervised fork) and how long each parent took to see its child end."""
    if shutil.which("strace") is None:
        return None
    log = work / "strace.txt"
    calls = "fsync,fdatasync,execve,wait4,clone,clone3,fork,vfork,exit_group"
    t0 = time.perf_counter()
    subprocess.run(["strace", "--seccomp-bpf", "-f", "-ttt", "-T", "-e", f"trace={calls}", "-o", str(log), *cmd],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    fsync: dict = {}
    born, exited, execs, reaped = {}, {}, {}, {}
    owner: dict = {}   # a thread -> the process it belongs to
    root = first = None
    pending = {}   # pid -> (time, text) of a call that another process's line interrupted
    for line in log.read_text().splitlines():
        m = re.match(r"(\d+)\s+([\d.]+)\s+(.*)", line)
        if not m:
            continue
        pid, t, rest = int(m.group(1)), float(m.group(2)), m.group(3)
        if root is None:
            root, first = pid, t
        if rest.startswith("+++ exited"):
            exited[pid] = t
            continue
        if "<unfinished" in rest:
            pending[pid] = (t, rest)
            continue
        if rest.startswith("<... "):
            t, head = pending.pop(pid, (t, ""))
            rest = head + rest
        took = re.search(r"<([\d.]+)>\s*$", rest)
        took = float(took.group(1)) if took else 0.0
        result = re.search(r"\)\s+=\s+(\d+)", rest)
        result = int(result.group(1)) if result else 0
        if rest.startswith(("fsync", "fdatasync")):
            who = owner.get(pid, pid)
            f = fsync.setdefault(who, [0, 0.0, t, t])
            f[0] += 1
            f[1] += took
            f[2], f[3] = min(f[2], t), max(f[3], t + took)
        elif rest.startswith("execve") and pid != root:
            execs[pid] = re.search(r'execve\("([^"]+)"', rest).group(1).rsplit("/", 1)[-1]
        elif rest.startswith(("clone", "fork", "vfork")) and result:
            if "CLONE_THREAD" in rest:
                owner[result] = owner.get(pid, pid)
            else:
                born[result] = t
        elif rest.startswith("wait4") and result:
            reaped[result] = t + took
    kids = [pid for pid in born if pid in exited and pid not in owner]
    return {"wall": wall, "fsync": fsync, "born": born, "exited": exited, "execs": execs, "reaped": reaped,
            "root": root, "children": kids, "first": first}


def part_breakdown(rep: Report, versions: list, work: Path, whole: dict | None) -> None:
    """Where a default run's wall time beyond its CPU time goes: the scheduler's figures of each process of the
    run, and the blocking system calls on its path (one run of each kind, the working tree)."""
    after = versions[0]
    out = work / "breakdown"
    ref = work / "breakdown-ref"
    process(run_command(after, WORKZONE, ref), env=after.env(), cwd=after.path)
    sumo_cmd = sumo_reference(ref, work / "breakdown-sumo", cacc=True, fcd=True)
    shutil.rmtree(out, ignore_errors=True)
    ours = _perf_sched(run_command(after, WORKZONE, out), work, after.env(), after.path)
    theirs = _perf_sched(sumo_cmd, work)
    rows = []
    for label, sched in (("sumo-platoon run", ours), ("plain sumo, CACC + --fcd-output", theirs)):
        if sched is None:
            continue
        for name, f in sorted(sched["processes"].items(), key=lambda kv: -kv[1]["cpu"]):
            if f["cpu"] >= 0.005:
                rows.append([label, name] + [f"{f[k]:.2f}" for k in ("cpu", "runnable", "disk", "asleep")])
        rows.append([label, "wall time of the whole command", f"{sched['wall']:.2f}", "", "", ""])
    if rows:
        rep.table("Where the wall time goes (perf sched, one run each): every process and thread of the command",
                  ["command", "process", "on a CPU [s]", "waiting for a CPU [s]", "blocked on the disk [s]",
                   "asleep [s]"], rows,
                  "Waiting for a CPU is time a process could have run while the machine's other processes held both "
                  "cores (preempted, or woken and not yet running).  Blocked on the disk: a file flushed (fsync) or "
                  "read.  Asleep: waiting for a child (the main process waits for netconvert and for the supervised "
                  "fork, which does the run), a pipe or a timer.  A process's figures add up to its lifetime.")
    traces, rows = {}, []
    for v in versions:
        shutil.rmtree(out, ignore_errors=True)
        traces[v.name] = _strace(run_command(v, WORKZONE, out), work, v.env(), v.path)
        if traces[v.name] is not None:
            rows += [[v.name] + r for r in _strace_rows(traces[v.name])]
    if rows:
        rep.table("Where the wall time goes (strace, one run of each version): the blocking system calls on the "
                  "run's path", ["version", "what", "count", "wall [s]"], rows,
                  "strace stops the process at these calls only (--seccomp-bpf), so the run keeps its pace.  The "
                  "supervised fork runs SUMO, the loop and the outputs; the main process commits the folder (every "
                  "file flushed at once) after it.  The fsyncs' seconds add up those of calls made at the same time.")
    rep.data["breakdown"] = {"sched": {"ours": ours, "sumo": theirs}, "strace": traces}


def _strace_rows(trace: dict) -> list:
    root = trace["root"]
    names = trace["execs"]
    rows = []
    for pid, (count, seconds, first, last) in sorted(trace["fsync"].items()):
        who = "the main process" if pid == root else names.get(pid, "the supervised fork")
        rows.append([f"fsync in {who}: the calls' own time, added up", str(count), f"{seconds:.3f}"])
        rows.append([f"fsync in {who}: from the first call to the end of the last", "", f"{last - first:.3f}"])
    for pid in trace["children"]:
        who = names.get(pid, "the supervised fork")
        life = trace["exited"][pid] - trace["born"][pid]
        rows.append([f"{who}: from its fork to its exit", "1", f"{life:.3f}"])
        if pid in trace["reaped"]:
            rows.append([f"{who}: from its exit until the main process has seen it end", "1",
                         f"{max(0.0, trace['reaped'][pid] - trace['exited'][pid]):.3f}"])
    kids = trace["children"]
    if kids and root in trace["exited"]:
        first_fork = min(trace["born"][p] for p in kids)
        last = max(trace["reaped"].get(p, trace["exited"][p]) for p in kids)
        rows.append(["main process: from its start to its first fork (interpreter, imports, scenario)", "1",
                     f"{first_fork - trace['first']:.3f}"])
        rows.append(["main process: from the last child's end to its own (commit: fsyncs, rename; the report)", "1",
                     f"{trace['exited'][root] - last:.3f}"])
    rows.append(["the whole command under strace", "1", f"{trace['wall']:.3f}"])
    return rows


#: (row label, the stages child's figure) for the where-the-time-goes table, each without the stages inside it
STAGE_ROWS = (
    ("python and this bench's own imports", lambda r: r["interpreter"]),
    ("importing the package (scenario, run, transaction)", lambda r: r["wall"]["imports"]),
    ("reading the scenario (load_scenario)", lambda r: r["wall"]["scenario"]),
    ("the run folder's lock and staging folder", lambda r: r["wall"]["folder: lock, staging"]),
    ("prepare (Run.begin): network, profiles, routes, files, the fleet, the theorem", lambda r: r["wall"]["prepare"]),
    ("SUMO loads network, routes and detectors (Loop.insert)", lambda r: r["wall"]["insert: SUMO loads"]),
    ("SUMO's first step (the insertion) and the take-over (Loop.insert)",
     lambda r: r["wall"]["insert"] - r["wall"]["insert: SUMO loads"]),
    ("loop: Fleet.step (members, read, road, law, actuator, caps, apply)", lambda r: r["wall"]["fleet.step"]),
    ("loop: Loop.record (checks, statistics, trajectory log)", lambda r: r["wall"]["loop.record"]),
    ("loop: Loop.advance (SUMO's step, hooks, collisions)", lambda r: r["wall"]["loop.advance"]),
    ("outputs (Run.conclude): log closed, SUMO closed, summary, detectors checked", lambda r: r["wall"]["outputs"]),
    ("the folder's commit: fsync of every file, the rename", lambda r: r["wall"]["commit: fsync, rename"]),
    ("total, from the process's start", lambda r: r["total"]),
)


def part_stages(rep: Report, versions: list, work: Path, repeat: int) -> None:
    """Where the time of a default run goes, stage by stage, for each version that has the stages' methods."""
    def measure(k, r):
        out = work / f"stages-{k}"
        shutil.rmtree(out, ignore_errors=True)
        return child("stages", WORKZONE, out, version=version_named(versions, k))

    res = measured([v.name for v in versions], repeat, measure)
    names = [v.name for v in versions if v.name in res]
    rows = [[label] + [fmt([get(t) for t in res[k]], 3) for k in names] for label, get in STAGE_ROWS]
    cpu = [[f"CPU of {stage}"] + [fmt([t["cpu"][stage] for t in res[k]], 3) for k in names]
           for stage in ("prepare", "insert", "loop", "outputs")]
    rep.table(f"Where the time of a default run goes (scenarios/workzone.toml), seconds, median of {repeat}",
              ["stage (wall time, then CPU time of the main ones)"] + names, rows + cpu,
              "The run is driven in one process through its public methods as the command drives it (without the "
              "supervised fork); each stage is timed without the stages inside it.  The loop's three stages are "
              "timed in wall time (reading the CPU clock costs a system call), the loop's CPU time as a whole."
              + missing_note(res, versions))
    rep.data["stages"] = res


def part_step(rep: Report, versions: list, work: Path, n: int, steps: int, repeat: int) -> None:
    """The controlled step for n vehicles (no log) against the I/O floor and bare SUMO, CPU time per step."""
    folder = work / f"step{n}"
    folder.mkdir()
    scen = long_platoon(folder, n, steps, full_log=False)
    kinds = ["bare", "floor"] + [v.name for v in versions]

    def measure(k, r):
        out = folder / f"{k}{r}"
        res = child("controlled" if k in ("after", "before") else k, scen, out, steps,
                    version=version_named(versions, k))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    cpu = {k: of(res[k], "step_cpu_seconds") for k in kinds}
    wall = {k: of(res[k], "step_seconds") for k in kinds}
    rows = [[k, fmt([c * 1e3 for c in cpu[k]], 3), fmt([w * 1e3 for w in wall[k]], 3),
             fmt(ratios(cpu[k], cpu["floor"])), fmt(ratios(cpu[k], cpu["bare"]))] for k in kinds]
    rep.table(f"Controlled step, N = {n}, one platoon, no log, {steps} steps, median of {repeat} [min-max]",
              ["kind", "CPU [ms/step]", "wall [ms/step]", "CPU / I/O floor", "CPU / bare SUMO"], rows,
              "bare: SUMO's own car-following model; I/O floor: read odometer and speed, set speed, every "
              "vehicle, no law.")
    rep.data[f"step{n}"] = {"cpu": cpu, "wall": wall}
    b = "before" in cpu
    rep.ratio_goal(f"controlled step / I/O floor, N = {n} (CPU)", 1.05, ratios(cpu["after"], cpu["floor"]),
                   ratios(cpu["before"], cpu["floor"]) if b else None)


def part_logged(rep: Report, versions: list, work: Path, repeat: int) -> None:
    """The paper scenario with each version's default log (detectors off) against its own libsumo I/O floor."""
    kinds = [v.name for v in versions] + ["iorun", "cacc"]

    def measure(k, r):
        out = work / f"logged-{k}{r}"
        res = child(k if k in ("cacc", "iorun") else "paper", WORKZONE, out, version=version_named(versions, k))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    cpu = {k: of(res[k], "cpu_seconds") for k in kinds}
    wall = {k: of(res[k], "wall_seconds") for k in kinds}
    rows = [[{"cacc": "SUMO's CACC (tau = T), no output",
              "iorun": "libsumo I/O floor: read and set every vehicle, no law, no log"}.get(
                  k, f"sumo-platoon, default log ({k})"),
             fmt(cpu[k], 2), fmt(wall[k], 2), fmt(ratios(cpu[k], cpu["iorun"])), fmt(ratios(cpu[k], cpu["cacc"]))]
            for k in kinds]
    rep.table(f"Logged run: the paper scenario (100 vehicles, 4500 steps, detectors off), median of {repeat}",
              ["kind", "CPU [s]", "wall [s]", "CPU / I/O floor", "CPU / CACC"], rows,
              "Measured inside the process from the scenario to the summary (the floor and SUMO's side: preparing "
              "the same route file and stepping it); the package's own imports are outside.")
    rep.data["logged"] = {"cpu": cpu, "wall": wall}
    b = "before" in cpu
    rep.ratio_goal("logged paper run / its libsumo I/O floor (CPU)", 1.25, ratios(cpu["after"], cpu["iorun"]),
                   ratios(cpu["before"], cpu["iorun"]) if b else None)


def part_membership(rep: Report, versions: list, work: Path, sizes, steps: int, repeat: int) -> None:
    """A platoon whose leader leaves and whose tail takes a vehicle every step, against fixed members (CPU)."""
    for size in sizes:
        folder = work / f"membership{size}"
        folder.mkdir()
        pool = sliding_pool(folder, size, steps)
        kinds = [f"{v.name} {kind}" for v in versions for kind in ("fixed", "changing")]

        def measure(k, r):
            name, kind = k.split()
            return child("group", pool, kind, size, steps, version=version_named(versions, name))

        res = measured(kinds, repeat, measure)
        names = [v.name for v in versions if f"{v.name} changing" in res]
        group = {k: of(res[k], "group_cpu_seconds") for k in kinds if k in res}
        loop = {k: of(res[k], "step_cpu_seconds") for k in kinds if k in res}
        rows = []
        for name in [v.name for v in versions]:
            for kind in ("fixed", "changing"):
                k = f"{name} {kind}"
                if k not in group:
                    continue
                both = name in names
                rows.append([name, kind, fmt([g * 1e6 for g in group[k]], 0), fmt([c * 1e6 for c in loop[k]], 0),
                             fmt(ratios(group[k], group[f"{name} fixed"])) if both else "-",
                             fmt(ratios(loop[k], loop[f"{name} fixed"])) if both else "-"])
        rep.table(f"Membership: a platoon of {size} attached with attach_platoon, its leader released and one "
                  f"vehicle joined at its tail every step, {steps} steps, median of {repeat}",
                  ["version", "members", "group CPU [us/step]", "loop CPU [us/step]", "group / fixed",
                   "loop / fixed"], rows,
                  "The group's CPU is its step and its changes (release, join); the loop's adds SUMO's step.  The "
                  "fixed platoon drives the same vehicles on the same road." + missing_note(res, versions))
        rep.data[f"membership{size}"] = {"group": group, "loop": loop}
        after = ratios(group["after changing"], group["after fixed"])
        before = ratios(group["before changing"], group["before fixed"]) if "before" in names else None
        rep.ratio_goal(f"a platoon of {size} changing members every step / fixed members (CPU of the group per "
                       "step)", 1.1, after, before)


def part_traffic(rep: Report, versions: list, work: Path, seconds: float, repeat: int) -> None:
    """Issue 22: an hour of motorway demand, every vehicle automated, per step against the read-and-set floor."""
    folder = work / "traffic"
    folder.mkdir()
    scen = motorway_hour(folder, seconds, 5000.0)
    kinds = ["floor"] + [v.name for v in versions]

    def measure(k, r):
        out = folder / f"{k}{r}"
        res = child("trafficfloor" if k == "floor" else "traffic", scen, out, version=version_named(versions, k))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    kinds = [k for k in kinds if k in res and k != "missing"]
    cpu = {k: of(res[k], "step_cpu_seconds") for k in kinds}
    rows = [[k, fmt([c * 1e3 for c in cpu[k]], 3), fmt(ratios(cpu[k], cpu["floor"])),
             fmt([r["vehicle_steps"] / r["steps"] for r in res[k]], 0), fmt(of(res[k], "automated"), 0)]
            for k in kinds]
    minutes = seconds / 60
    rep.table(f"Automated vehicles in traffic: {minutes:g} min of motorway demand (5000 cars/h, 3 lanes, 5 km with a "
              f"1 km zone at 80 km/h), every car automated, no log, median of {repeat}",
              ["kind", "CPU [ms/step]", "CPU / floor", "vehicles driven per step", "vehicles taken over"], rows,
              "The floor takes each departing vehicle over (speed mode 25, lane-change mode 1621), then reads every "
              "vehicle's odometer, speed and leader (getLeader, 150 m) and sets its speed to v_d at its place, "
              "each step." + missing_note(res, versions))
    rep.data["traffic"] = cpu
    rep.ratio_goal(f"{minutes:g} min of automated motorway traffic / read-and-set floor (CPU per step)", 1.3,
                   ratios(cpu["after"], cpu["floor"]), ratios(cpu["before"], cpu["floor"]) if "before" in cpu else None)


def part_takeover(rep: Report, versions: list, work: Path, sizes, newcomers: int, repeat: int) -> None:
    """The CPU time of taking one vehicle over, with more and more automated vehicles driving."""
    scenarios = {}
    for n in sizes:
        folder = work / f"takeover{n}"
        folder.mkdir()
        scenarios[n] = takeover_road(folder, n, newcomers)
    kinds = [f"{name} {n}" for name in ["floor"] + [v.name for v in versions] for n in sizes]

    def measure(k, r):
        name, n = k.split()
        out = work / f"takeover{n}" / f"{name}{r}"
        res = child("takeoverfloor" if name == "floor" else "takeover", scenarios[int(n)], out,
                    version=version_named(versions, name))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    kinds = [k for k in kinds if k in res and k != "missing"]
    per = {k: [statistics.median(r["takeover_cpu_seconds"]) for r in res[k]] for k in kinds}
    beyond = {k: [a - b for a, b in zip(per[k], per[f"floor {k.split()[1]}"])] for k in kinds}
    rows = []
    for k in kinds:
        name, n = k.split()
        first = f"{name} {sizes[0]}"
        seen = [s for r in res[k] for s in r["fleet"]]
        rows.append([name, f"{int(n):,}", f"{min(seen)}-{max(seen)}", fmt([p * 1e6 for p in per[k]], 1),
                     fmt(ratios(per[k], per[first])),
                     fmt([b * 1e6 for b in beyond[k]], 1) if name != "floor" else "-",
                     fmt(ratios(beyond[k], beyond[first])) if name != "floor" else "-"])
    rep.table(f"Taking a vehicle over: {newcomers} vehicles departing one at a time while the others drive, "
              f"median of {repeat}",
              ["kind", "vehicles on the road", "fleet at the take-overs", "CPU per take-over [us]",
               f"/ with {sizes[0]:,}", "beyond the floor [us]", f"beyond / with {sizes[0]:,}"], rows,
              "Ours: Traffic.depart with the one departed vehicle (its type switched, its route's v_d found, SUMO's "
              "modes set, a row of the arrays taken), timed within the run.  The floor: the libsumo calls such a "
              "take-over makes, in a loop of libsumo alone that reads and sets every vehicle each step.  Before each "
              "take-over timed, 64 MiB are read so that the CPU's caches are as cold with 100 vehicles as with 5000.  "
              "Each repetition's figure is the median of its take-overs." + missing_note(res, versions))
    rep.data["takeover"] = per
    big, small = f"after {sizes[-1]}", f"after {sizes[0]}"
    bb, bs = f"before {sizes[-1]}", f"before {sizes[0]}"
    rep.ratio_goal(f"take-over with {sizes[-1]:,} vehicles driving / with {sizes[0]:,} (CPU per vehicle: constant)",
                   1.2, ratios(per[big], per[small]), ratios(per[bb], per[bs]) if bb in per else None)


def part_startup(rep: Report, versions: list, work: Path, repeat: int, ref: Path) -> None:
    """A one-step run, whole process: from the command to SUMO's first step, and the little after it."""
    sumo_cmd = sumo_reference(ref, work / "startup-sumo", cacc=False, fcd=False, end=0.1)
    floor_cmd = [sys.executable, "-c", "import sys, numpy, libsumo; libsumo.start(sys.argv[1:]); "
                 "libsumo.simulationStep(); libsumo.close()", *sumo_cmd]
    wall = {v.name: [] for v in versions} | {"floor": [], "sumo": []}
    for r in range(repeat):
        for v in versions:
            out = work / f"startup-{v.name}"
            shutil.rmtree(out, ignore_errors=True)
            wall[v.name].append(process(run_command(v, WORKZONE, out, "--end", "0.1"), env=v.env(),
                                        cwd=v.path)["wall"])
        wall["floor"].append(process(floor_cmd)["wall"])
        wall["sumo"].append(process(sumo_cmd)["wall"])
    beyond = {n: [a - b for a, b in zip(w, wall["sumo"])] for n, w in wall.items() if n != "sumo"}
    labels = {"floor": "python: import numpy and libsumo, SUMO's first step", "sumo": "sumo, the same command line"}
    rows = [[labels.get(n, f"sumo-platoon run --end 0.1 ({n})"), fmt(w, 2), fmt(beyond[n], 2) if n != "sumo" else "0"]
            for n, w in wall.items()]
    rep.table(f"Start-up: a one-step run, whole process, median of {repeat} [min-max]",
              ["process", "wall [s]", "beyond sumo's [s]"], rows,
              "An upper bound of the time from the command to SUMO's first step: it includes the short finish "
              "of a one-step run.  The python row is the floor of any Python program driving SUMO through libsumo.")
    rep.data["startup"] = wall
    rep.goal("start-up beyond sumo's own [s]", "<= 0.3", fmt(beyond["before"], 2) if "before" in beyond else "-",
             fmt(beyond["after"], 2), spread(beyond["after"])[0] <= 0.3)


def part_memory(rep: Report, versions: list, work: Path, steps: int, ref: Path | None) -> None:
    """Peak memory of 5000 vehicles with the default log, and what any libsumo + pyarrow process needs."""
    folder = work / "memory"
    folder.mkdir()
    scen = long_platoon(folder, 5000, steps, full_log=True)
    rows, rss = [], {}
    for v in versions:
        res = child("controlled", scen, folder / f"run-{v.name}", steps, version=v)
        rss[v.name] = res["max_rss_mib"]
        rows.append([f"sumo-platoon ({v.name})", "5000", str(steps), f"{res['max_rss_mib']:.0f}",
                     f"{res['trajectory_rows']:,}", f"{folder_mib(folder / f'run-{v.name}'):.0f}"])
        shutil.rmtree(folder / f"run-{v.name}", ignore_errors=True)
    if ref is not None:
        floor = child("memfloor", ref, folder / "floor", version=versions[0])
        rows.append(["numpy + libsumo + pyarrow, SUMO running the paper scenario with every vehicle read and set, "
                     "one Parquet row group written", "100", "4499", f"{floor['max_rss_mib']:.0f}", "-", "-"])
    rep.table("Peak memory (max RSS of the process), default log", ["process", "vehicles", "steps", "peak RSS [MiB]",
                                                                   "rows logged", "folder [MiB]"], rows,
              "The last row is the floor under the paper scenario's peak: libsumo's wheel links GDAL, PROJ, Arrow "
              "and the GUI libraries, and pyarrow adds its own once it writes.")
    rep.data["memory"] = rss
    rep.goal(f"peak RSS, 5000 vehicles x {steps} steps [MiB]", "<= 400",
             f"{rss['before']:.0f}" if "before" in rss else "-", f"{rss['after']:.0f}", rss["after"] <= 400)


def part_many(rep: Report, versions: list, work: Path, steps: int, repeat: int, platoons: int = 100,
              size: int = 50) -> None:
    """Many platoons with SUMO's own traffic, per step (CPU), against the I/O floor of the same vehicles."""
    folder = work / "many"
    folder.mkdir()
    scen = many_platoons(folder, steps, platoons, size)
    kinds = ["floor"] + [v.name for v in versions]

    def measure(k, r):
        out = folder / f"{k}{r}"
        res = child("controlled" if k != "floor" else "floor", scen, out, steps, version=version_named(versions, k))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    cpu = {k: of(res[k], "step_cpu_seconds") for k in kinds}
    rows = [[k, fmt([c * 1e3 for c in cpu[k]], 2), fmt(ratios(cpu[k], cpu["floor"]))] for k in kinds]
    rep.table(f"Many platoons: {platoons} platoons of {size} on 4 lanes, 500 vehicles of SUMO's own on a fifth, "
              f"no log, {steps} steps, median of {repeat}", ["kind", "CPU [ms/step]", "CPU / I/O floor"], rows)
    rep.data["many"] = cpu
    rep.ratio_goal(f"{platoons} platoons of {size} / I/O floor (CPU per step)", 1.2,
                   ratios(cpu["after"], cpu["floor"]), ratios(cpu["before"], cpu["floor"]) if "before" in cpu else None)


def part_setup(rep: Report, versions: list, work: Path, sizes) -> None:
    """Set-up time by platoon size, ours and SUMO's; then SIGTERM at several moments of the largest one."""
    rows, data = [], {}
    scenarios = {}
    for n in sizes:
        folder = work / f"setup{n}"
        folder.mkdir()
        scenarios[n] = long_platoon(folder, n, 2, full_log=False)
        for v in versions:
            res = child("setup", scenarios[n], folder / f"run-{v.name}", version=v)
            shutil.rmtree(folder / f"run-{v.name}", ignore_errors=True)
            if "missing" in res:   # a version without the run's public methods
                continue
            ours = res["ours_before"] + res["ours_after"]
            data[(v.name, n)] = res
            rows.append([v.name, f"{n:,}", f"{ours:.2f}", f"{ours / n * 1e6:.0f}", f"{res['sumo_load']:.2f}",
                         f"{res['sumo_insert']:.2f}", f"{res['sumo_insert'] / n ** 2 * 1e9:.1f}"])
    rep.table("Set-up by platoon size (one lane; from the prepared scenario to the first control step)",
              ["version", "vehicles", "ours [s]", "ours per vehicle [us]", "SUMO loading [s]",
               "SUMO's insertion [s]", "insertion / n^2 [ns]"], rows,
              "SUMO inserts each vehicle after scanning every vehicle already on its lane "
              "(MSLane::getFollowersOnConsecutive), so its first step grows with the square of a platoon on one "
              "lane; ours is the preparation in Python before SUMO's part, and the take-over after it (timed by "
              "doing it once more: Fleet.attach sets the same modes again).")
    rep.data["setup"] = {f"{k[0]} {k[1]}": v for k, v in data.items()}
    big = max(sizes)
    per = [(data[("after", n)]["ours_before"] + data[("after", n)]["ours_after"]) / n for n in sizes]
    # linear: the largest platoon costs us no more per vehicle than the cheapest size did (fixed costs aside)
    linear = per[-1] <= 1.5 * min(per)
    rep.goal(f"our set-up linear up to {big:,} vehicles (per-vehicle cost of the largest within 1.5x of the "
             "lowest); SUMO's share in its table", "linear, SUMO's share measured", "-",
             f"{per[-1] * 1e6:.0f} us/vehicle at {big:,} (lowest {min(per) * 1e6:.0f})", linear)
    part_sigterm(rep, versions, work, scenarios[big], data[("after", big)])


def _setup_phase(out: Path) -> str:
    """The phase a run into ``out`` is in: its staging folder's summary says it (older versions: sumo.log in ``out``)."""
    for staging in out.parent.glob(f".{out.name}.staging-*"):
        try:
            return json.loads((staging / "summary.json").read_text()).get("phase", "preparing")
        except (OSError, ValueError):
            return "preparing"
    return "SUMO's set-up" if (out / "sumo.log").exists() else "preparing"


def part_sigterm(rep: Report, versions: list, work: Path, scenario: Path, setup: dict) -> None:
    """SIGTERM sent during a big set-up: how long until the process has ended."""
    import signal

    span = setup["ours_before"] + setup["sumo_load"] + setup["sumo_insert"] + setup["ours_after"]
    # after about a second of interpreter and imports: halfway through our preparation, then three moments of
    # SUMO's loading and insertion
    sumo = setup["sumo_load"] + setup["sumo_insert"]
    moments = [0.5 * setup["ours_before"]] + [setup["ours_before"] + f * sumo for f in (0.1, 0.5, 0.9)]
    rows, worst = [], {}
    for v in versions:
        for moment in moments:
            out = work / f"sigterm-{v.name}"
            shutil.rmtree(out, ignore_errors=True)
            proc = subprocess.Popen(run_command(v, scenario, out), env=v.env(), cwd=v.path,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(1.0 + moment)
            phase = _setup_phase(out)
            t0 = time.perf_counter()
            proc.send_signal(signal.SIGTERM)
            try:
                code = proc.wait(timeout=600)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
            latency = time.perf_counter() - t0
            status = json.loads((out / "summary.json").read_text()).get("status") \
                if (out / "summary.json").is_file() else "-"
            worst[v.name] = max(worst.get(v.name, 0.0), latency)
            rows.append([v.name, f"{1.0 + moment:.1f} s", phase, f"{latency:.2f}", str(code), status])
    rep.table(f"SIGTERM during the set-up of {setup['vehicles']:,} vehicles (about {span:.0f} s)",
              ["version", "sent at", "phase", "until the process ended [s]", "exit status", "summary status"], rows,
              "The phase is what the run folder said when the signal was sent (the staging folder's summary.json, "
              "or sumo.log for a version without one).  While SUMO itself loads and inserts (single calls that "
              "hold the interpreter) the command kills the run's process after a short grace and writes the "
              "summary; while the run is prepared in Python the run stops by itself.  Either way the summary "
              "status should be interrupted.")
    rep.goal("SIGTERM during a big set-up [s]", "<= 1", f"{worst['before']:.2f}" if "before" in worst else "-",
             f"{worst['after']:.2f}", worst["after"] <= 1.0)


def part_sweep(rep: Report, versions: list, work: Path) -> None:
    """A 16-case sweep of the paper scenario (60 s each), 2 workers against 1 (the working tree only)."""
    sweep = work / "sweep.toml"
    sweep.write_text(f'scenario = "{WORKZONE}"\n[set]\nsimulation.end = 60.0\ndetectors.enabled = false\n[grid]\n'
                     'platoon.time_headway = [0.9, 1.0, 1.1, 1.2]\nprofile.ramp_length = [400.0, 500.0, 600.0, 700.0]\n')
    t = {}
    for workers in (1, 2):
        t[workers] = process([sys.executable, "-m", "sumo_platoon", "sweep", str(sweep), "--out",
                              str(work / f"sweep{workers}"), "--workers", str(workers), "--no-progress"],
                             env=versions[0].env(), cwd=ROOT)["wall"]
    rep.table("Sweep: 16 cases of 60 s", ["workers", "wall [s]", "/ serial"],
              [["1", f"{t[1]:.1f}", "1"], ["2", f"{t[2]:.1f}", f"{t[2] / t[1]:.3f}"]])


# --- main ------------------------------------------------------------------------------------------
PARTS = ("whole", "breakdown", "stages", "step", "logged", "membership", "traffic", "takeover", "startup", "memory",
         "many", "setup")
MORE = ("sweep",)


def versions_of(baseline: str, work: Path) -> list[Version]:
    before = baseline_version(baseline, work)
    return [current_version()] + ([before] if before else [])


def write_markdown(path: Path, text: str) -> None:
    """Put ``text`` between the bench markers of ``path`` (the page's own words stay as they are)."""
    page = path.read_text() if path.is_file() else f"{MARK_BEGIN}\n{MARK_END}\n"
    if MARK_BEGIN not in page or MARK_END not in page:
        page += f"\n{MARK_BEGIN}\n{MARK_END}\n"
    head, rest = page.split(MARK_BEGIN, 1)
    _, tail = rest.split(MARK_END, 1)
    path.write_text(f"{head}{MARK_BEGIN}\n{text}{MARK_END}{tail}")


def run_parts(rep: Report, parts: set, versions: list, work: Path, repeat: int, quick: bool) -> None:
    """Every part asked for, in the order of :data:`PARTS`."""
    ref = None
    if "whole" in parts:
        ref = part_whole(rep, versions, work, repeat)
    if "breakdown" in parts:
        part_breakdown(rep, versions, work, rep.data.get("whole"))
    if "stages" in parts:
        part_stages(rep, versions, work, max(3, repeat // 2))
    if "step" in parts:
        part_step(rep, versions, work, 1000, 300 if quick else 600, repeat)
    if "logged" in parts:
        part_logged(rep, versions, work, repeat)
    if "membership" in parts:
        part_membership(rep, versions, work, [100, 1000], 200 if quick else 400, repeat)
    if "traffic" in parts:
        part_traffic(rep, versions, work, 600.0 if quick else 3600.0, repeat)
    if "takeover" in parts:
        part_takeover(rep, versions, work, [100, 1000, 5000], 10 if quick else 20, repeat)
    if "startup" in parts:
        if ref is None:
            ref = work / "whole-reference"
            process(run_command(versions[0], WORKZONE, ref), env=versions[0].env(), cwd=ROOT)
        part_startup(rep, versions, work, repeat, ref)
    if "memory" in parts:
        part_memory(rep, versions, work, 300 if quick else 900, ref)
    if "many" in parts:
        part_many(rep, versions, work, 30 if quick else 100, repeat)
    if "setup" in parts:
        part_setup(rep, versions, work, [1000, 5000, 10000] if quick else [1000, 5000, 10000, 20000])
    if "sweep" in parts:
        part_sweep(rep, versions, work)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 repetitions, fewer steps, 10 minutes of traffic (a "
                                                          "quarter of an hour instead of about an hour and a half)")
    ap.add_argument("--baseline", default="main", help="git revision to measure beside the working tree "
                                                        "('none': the working tree alone)")
    ap.add_argument("--repeat", type=int, help="repetitions of each comparison (default 7, --quick 3)")
    ap.add_argument("--only", default=",".join(PARTS), help=f"comma-separated parts: {', '.join(PARTS + MORE)}")
    ap.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    ap.add_argument("--markdown", type=Path, help="write the tables between the bench markers of this file")
    args = ap.parse_args(argv)
    parts = set(args.only.split(","))
    unknown = parts - set(PARTS + MORE)
    if unknown:
        ap.error(f"--only: unknown part(s) {', '.join(sorted(unknown))}; known: {', '.join(PARTS + MORE)}")
    repeat = args.repeat or (3 if args.quick else 7)
    command = "python tools/bench.py " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    rep = Report()
    begin_load = load()
    started = time.strftime("%Y-%m-%d %H:%M")
    print(f"sumo-platoon bench, {started}: load average {begin_load} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="sumo-platoon-bench-") as tmp:
        work = Path(tmp)
        versions = versions_of(args.baseline, work)
        for v in versions:
            print(f"  {v.name}: {v.revision}")
        t0 = time.perf_counter()
        run_parts(rep, parts, versions, work, repeat, args.quick)
        minutes = (time.perf_counter() - t0) / 60
    end_load = load()
    rep.table("Goals", ["goal", "target", "before", "after", ""], rep.goals)
    print(f"\nload average {begin_load} at the start, {end_load} at the end; {minutes:.0f} min")
    if args.json:
        args.json.write_text(json.dumps(rep.data | {"goals": rep.goals}, indent=1, default=str) + "\n")
    if args.markdown:
        header = [f"Measured {started} by `{command}` in {minutes:.0f} min on {machine()}; load average "
                  f"{begin_load} at the start and {end_load} at the end (1, 5, 15 minutes).",
                  "",
                  "Versions: " + "; ".join(f"{v.name} = {v.revision}" for v in versions) + ".  Figures are medians "
                  f"of {repeat} repetitions (stages: {max(3, repeat // 2)}) with the smallest and largest in "
                  "brackets; a ratio is the median of the ratios of each repetition's pair."]
        write_markdown(args.markdown, rep.markdown(header))
        print(f"wrote {args.markdown}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "_child":
        child_main(sys.argv[2], sys.argv[3:])
    else:
        sys.exit(main())

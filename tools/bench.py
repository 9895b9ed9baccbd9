"""Benchmark of sumo-platoon against SUMO itself and against an earlier version, as ratios measured in one run.

    python tools/bench.py [--quick] [--baseline REV] [--repeat N] [--only PARTS] [--markdown docs/performance.md]

Every goal of issue 15 is one part (``--only`` takes a comma-separated list):

- ``whole``   the default ``sumo-platoon run scenarios/workzone.toml`` as a whole process against plain
              ``sumo`` on the same command line with SUMO's CACC (tau = T) and ``--fcd-output``; the run
              folder's size and the process's peak memory come from the same runs;
- ``startup`` a one-step run, whole process, against SUMO's own one-step run;
- ``stages``  where the time of a default run goes, stage by stage;
- ``memory``  peak memory of 5000 vehicles over 900 steps with the default log;
- ``step``    the controlled step for N vehicles against the libsumo I/O floor (read odometer and
              speed, set speed, every vehicle, no law) and bare SUMO (CPU time);
- ``logged``  the paper scenario with the default log (detectors off) against SUMO's CACC;
- ``many``    100 platoons of 50 on a five-lane road with SUMO's own traffic, per step, against the
              I/O floor of the same vehicles;
- ``setup``   set-up time by platoon size, ours and SUMO's share; SIGTERM during the largest one;
- ``sweep``   (not in the default list) a 16-case sweep, 2 workers against 1.

Each measurement runs in a fresh child process (one libsumo per process), the kinds compared are
interleaved (a slow phase of the machine hits all of them), and every ratio is the median of the
ratios of each repetition, with their spread.  ``--baseline REV`` (default ``main``) measures the
package of that git revision beside the working tree's in the same run ("before" and "after");
``--baseline none`` skips it.  ``--markdown FILE`` writes the tables between the ``bench`` markers
of FILE.
"""
from __future__ import annotations

import argparse
import inspect
import json
import os
import platform
import re
import resource
import shlex
import shutil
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


def cacc_routes(routes: Path, time_headway: float, length: float) -> str:
    """The route file with the platoon's vType replaced by SUMO's CACC at tau = T."""
    cacc = (f'<vType id="platoon_type" carFollowModel="CACC" tau="{time_headway}" length="{length}" minGap="0" '
            'accel="2.6" decel="4.5" emergencyDecel="9" speedFactor="1" speedDev="0" sigma="0"/>')
    return re.sub(r"<vType [^>]*/>", cacc, routes.read_text(), count=1)


# --- child measurements (each in its own process; the package is the tree on sys.path) --------------
def _started(scenario: Path, out: Path, overrides=None):
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.prepare.command import sumo_command
    from sumo_platoon.sumo.kernel import SumoKernel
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
    from sumo_platoon.sumo.prepare.command import sumo_command
    from sumo_platoon.sumo.kernel import SumoKernel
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
    """Wall time spent in patched methods, by stage; ``first_step`` when SUMO's first step returned."""

    def __init__(self, spawned: float):
        self.spawned = spawned
        self.seconds: dict[str, float] = {}
        self.inside: list[str] = []
        self.first_step: float | None = None

    def wrap(self, owner, name: str, stage: str, top: bool = False):
        inner = getattr(owner, name)
        clock = self

        def timed(*args, **kwargs):
            if not top and not clock.inside:
                return inner(*args, **kwargs)
            key = stage if top else f"{clock.inside[0]}.{stage}"   # an inner stage under its outermost one
            clock.inside.append(stage)
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                clock.seconds[key] = clock.seconds.get(key, 0.0) + time.perf_counter() - t0
                clock.inside.pop()
                if stage == "sumo_step" and clock.first_step is None:
                    clock.first_step = time.perf_counter() - clock.spawned

        setattr(owner, name, timed)


def child_stages(scenario: Path, out: Path, spawned: float) -> dict:
    """A default ``sumo-platoon run`` in this process with timers on its stages (any version of the package).

    Stages are measured inclusively; the report takes the inner ones out of the outer ones.
    """
    begun = time.perf_counter() - spawned   # the interpreter's own start, and this file's imports
    t0 = time.perf_counter()
    import sumo_platoon.cli as cli
    from sumo_platoon.sumo import hooks, kernel, run

    imported = time.perf_counter() - t0
    clock = _Clock(spawned)
    for name, stage in (("start", "prepare"), ("insert", "insert"), ("step", "loop"), ("close", "close"),
                        ("finish", "finish")):
        clock.wrap(run.Run, name, stage, top=True)
    clock.wrap(kernel, "_import_backend", "libsumo_import")
    clock.wrap(kernel.SumoKernel, "start", "sumo_load")
    clock.wrap(kernel.SumoKernel, "step", "sumo_step")
    clock.wrap(run.TrajectoryLog, "log", "log")
    clock.wrap(hooks.DetectorHook, "after_run", "validation")
    if "isolate" in inspect.signature(run.run_scenario).parameters:
        # the command runs SUMO in a supervised fork, where these timers would not be seen: here it runs in
        # this process (the whole-process figures include the fork)
        whole = run.run_scenario
        run.run_scenario = lambda *a, **kw: whole(*a, **(kw | {"isolate": False}))
    t1 = time.perf_counter()
    with open(os.devnull, "w") as sink:
        stdout, sys.stdout = sys.stdout, sink
        try:
            code = cli.main(["run", str(scenario), "--out", str(out), "--no-progress"])
        finally:
            sys.stdout = stdout
    total = time.perf_counter() - spawned
    return {"interpreter": begun, "imports": imported, "cli": time.perf_counter() - t1, "total": total,
            "first_step": clock.first_step, "stages": clock.seconds, "code": code}


def child_setup(scenario: Path, out: Path) -> dict:
    """The set-up of a run, split: ours before SUMO starts, SUMO loading, SUMO's first step (the insertion), ours after."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo import kernel as kernel_module
    from sumo_platoon.sumo.run import Run

    run = Run(load_scenario(scenario), out, progress=False, hooks=[])
    t0 = time.perf_counter()
    run.start()
    t1 = time.perf_counter()
    clock = _Clock(t0)
    for name, stage in (("start", "sumo_load"), ("step", "sumo_insert")):
        clock.wrap(kernel_module.SumoKernel, name, stage, top=True)
    run.insert()
    t2 = time.perf_counter()
    run.close()
    sumo = clock.seconds.get("sumo_load", 0.0) + clock.seconds.get("sumo_insert", 0.0)
    return {"ours_before": t1 - t0, "sumo_load": clock.seconds.get("sumo_load", 0.0),
            "sumo_insert": clock.seconds.get("sumo_insert", 0.0), "ours_after": t2 - t1 - sumo,
            "vehicles": sum(len(pp.ids) for pp in run.p.platoons)}


def child_memory_floor(run_dir: Path, out: Path) -> dict:
    """What any process pays that drives SUMO through libsumo and writes Parquet: numpy, libsumo and
    pyarrow imported, SUMO running a run folder's own command line with every platoon vehicle read and
    commanded each step, and one Parquet row group written."""
    from collections import deque

    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    import libsumo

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
            "cacc": child_cacc, "iorun": child_io_run, "stages": child_stages, "setup": child_setup, "memfloor": child_memory_floor}


def child_main(kind: str, args: list[str]) -> None:
    spawned = float(os.environ.get("BENCH_SPAWNED", "nan"))
    sys.path.insert(0, os.environ.get("BENCH_TREE", str(ROOT)))
    paths = [Path(a) if i < 2 else a for i, a in enumerate(args)]
    extra = [int(a) if a.isdigit() else a for a in paths[2:]]
    res = CHILDREN[kind](*paths[:2], *(extra + ([spawned] if kind == "stages" else [])))
    # the process's peak resident memory, libsumo included (kB on Linux)
    res["max_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps(res))


# --- the parent: versions, processes, figures ------------------------------------------------------
class Version:
    """A version of the package: the working tree ("after") or a git revision extracted to a folder ("before")."""

    def __init__(self, name: str, path: Path, revision: str):
        self.name, self.path, self.revision = name, path, revision

    def env(self, **extra) -> dict:
        return dict(os.environ, BENCH_TREE=str(self.path), PYTHONPATH=str(self.path), **extra)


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

    def goal(self, name: str, target: str, before: str, after: str, met: bool | None) -> None:
        self.goals.append([name, target, before, after, "-" if met is None else ("met" if met else "NOT met")])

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
                    "user + system time of the process and its children (netconvert); on a shared machine it "
                    "moves much less than the wall time.")
    rep.data["whole"] = figures
    a, b = figures["after"], figures.get("before")
    ratio_a = spread(ratios(a["cpu"], figures["sumo"]["cpu"]))[0]
    rep.goal("whole process / plain sumo (CPU; wall in its table)", "<= 1.0",
             fmt(ratios(b["cpu"], figures["sumo"]["cpu"])) if b else "-",
             fmt(ratios(a["cpu"], figures["sumo"]["cpu"])), ratio_a <= 1.0)
    rep.goal("run folder [MB]", "<= 25", fmt(b["size"], 1) if b else "-", fmt(a["size"], 1),
             spread(a["size"])[0] <= 25)
    rep.goal("peak RSS, paper scenario [MiB]", "<= 150", fmt(b["rss"], 0) if b else "-", fmt(a["rss"], 0),
             spread(a["rss"])[0] <= 150)
    return ref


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
              "of a one-step run.  The stages table has the exact time to the first step.  The python row is "
              "the floor of any Python program driving SUMO through libsumo.")
    rep.data["startup"] = wall
    rep.goal("start-up beyond sumo's own [s]", "<= 0.3", fmt(beyond["before"], 2) if "before" in beyond else "-",
             fmt(beyond["after"], 2), spread(beyond["after"])[0] <= 0.3)


#: (row label, how to compute it from a stages child's result) for the where-the-time-goes table
def _stage_rows(res: dict) -> dict:
    s = res["stages"]
    get = s.get
    loop_sumo, log = get("loop.sumo_step", 0.0), get("loop.log", 0.0)
    return {
        "python and this bench's own imports": res["interpreter"],
        "importing the package (sumo_platoon.cli, .sumo.run)": res["imports"],
        "reading the scenario (CLI)": res["cli"] - sum(get(k, 0.0) for k in ("prepare", "insert", "loop", "close",
                                                                              "finish")),
        "prepare: libsumo import": get("prepare.libsumo_import", 0.0),
        "prepare: network, profiles, routes, files, controllers, theorem": get("prepare", 0.0)
        - get("prepare.libsumo_import", 0.0),
        "SUMO loads network, routes and detectors": get("insert.sumo_load", 0.0),
        "SUMO's first step (the insertion)": get("insert.sumo_step", 0.0),
        "taking the platoon over": get("insert", 0.0) - get("insert.sumo_load", 0.0) - get("insert.sumo_step", 0.0),
        "loop: controllers, statistics": get("loop", 0.0) - loop_sumo - log,
        "loop: trajectory log": log,
        "loop: SUMO's steps": loop_sumo,
        "closing the log and SUMO": get("close", 0.0),
        "finish: summary, vehicles.csv": get("finish", 0.0) - get("finish.validation", 0.0),
        "finish: detector outputs and validation": get("finish.validation", 0.0),
        "total": res["total"],
        "from the command to SUMO's first step": res["first_step"],
    }


def part_stages(rep: Report, versions: list, work: Path, repeat: int) -> None:
    """Where the time of a default run goes, stage by stage, for each version."""
    table = {v.name: [] for v in versions}
    for r in range(repeat):
        for v in versions:
            out = work / f"stages-{v.name}"
            shutil.rmtree(out, ignore_errors=True)
            table[v.name].append(_stage_rows(child("stages", WORKZONE, out, version=v)))
    labels = list(table["after"][0])
    rows = [[label] + [fmt([t[label] for t in table[v.name]], 3) for v in versions] for label in labels]
    rep.table(f"Where the time of a default run goes (scenarios/workzone.toml), wall seconds, median of {repeat}",
              ["stage"] + [v.name for v in versions], rows,
              "Each stage without the stages inside it; the run is `sumo-platoon run` called in a child process "
              "with timers on the package's methods.")
    rep.data["stages"] = table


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
        rep.data["memory_floor_mib"] = floor["max_rss_mib"]
    rep.table("Peak memory (max RSS of the process), default log", ["process", "vehicles", "steps", "peak RSS [MiB]",
                                                                   "rows logged", "folder [MiB]"], rows,
              "The last row is the floor under the paper scenario's peak: libsumo alone brings about 80 MiB "
              "(its wheel links GDAL, PROJ, Arrow and the GUI libraries), pyarrow about 35 MiB once it writes.")
    rep.data["memory"] = rss
    rep.goal(f"peak RSS, 5000 vehicles x {steps} steps [MiB]", "<= 400",
             f"{rss['before']:.0f}" if "before" in rss else "-", f"{rss['after']:.0f}", rss["after"] <= 400)


def part_step(rep: Report, versions: list, work: Path, sizes, steps: int, repeat: int) -> None:
    """The controlled step for N vehicles (no log) against the I/O floor and bare SUMO, CPU time per step."""
    for n in sizes:
        folder = work / f"step{n}"
        folder.mkdir()
        scen = long_platoon(folder, n, steps, full_log=False)
        kinds = ["bare", "floor"] + [v.name for v in versions]
        cpu = {k: [] for k in kinds}
        wall = {k: [] for k in kinds}
        for r in range(repeat):   # interleaved, so slow phases of the machine hit every kind
            for k in kinds:
                version = next((v for v in versions if v.name == k), versions[0])
                res = child("controlled" if k in ("after", "before") else k, scen, folder / f"{k}{r}", steps,
                            version=version)
                cpu[k].append(res["step_cpu_seconds"])
                wall[k].append(res["step_seconds"])
                shutil.rmtree(folder / f"{k}{r}", ignore_errors=True)
        rows = [[k, fmt([c * 1e3 for c in cpu[k]], 3), fmt([w * 1e3 for w in wall[k]], 3),
                 fmt(ratios(cpu[k], cpu["floor"])), fmt(ratios(cpu[k], cpu["bare"]))] for k in kinds]
        rep.table(f"Controlled step, N = {n}, one platoon, no log, {steps} steps, median of {repeat} [min-max]",
                  ["kind", "CPU [ms/step]", "wall [ms/step]", "CPU / I/O floor", "CPU / bare SUMO"], rows,
                  "bare: SUMO's own car-following model; I/O floor: read odometer and speed, set speed, every "
                  "vehicle, no law.")
        rep.data[f"step{n}"] = {"cpu": cpu, "wall": wall}
        if n == 1000:
            b = "before" in cpu
            rep.goal("controlled step / I/O floor, N = 1000 (CPU)", "<= 1.05",
                     fmt(ratios(cpu["before"], cpu["floor"])) if b else "-", fmt(ratios(cpu["after"], cpu["floor"])),
                     spread(ratios(cpu["after"], cpu["floor"]))[0] <= 1.05)
            rep.goal("controlled step / bare SUMO, N = 1000 (CPU)", "<= 1.5",
                     fmt(ratios(cpu["before"], cpu["bare"])) if b else "-", fmt(ratios(cpu["after"], cpu["bare"])),
                     spread(ratios(cpu["after"], cpu["bare"]))[0] <= 1.5)


def part_logged(rep: Report, versions: list, work: Path, repeat: int) -> None:
    """The paper scenario with each version's default log (detectors off) against SUMO's CACC with no output."""
    kinds = [v.name for v in versions] + ["iorun", "cacc"]
    cpu, wall = {k: [] for k in kinds}, {k: [] for k in kinds}
    for r in range(repeat):
        for k in kinds:
            version = next((v for v in versions if v.name == k), versions[0])
            res = child(k if k in ("cacc", "iorun") else "paper", WORKZONE, work / f"logged-{k}{r}", version=version)
            cpu[k].append(res["cpu_seconds"])
            wall[k].append(res["wall_seconds"])
            shutil.rmtree(work / f"logged-{k}{r}", ignore_errors=True)
    rows = [[{"cacc": "SUMO's CACC (tau = T), no output",
              "iorun": "libsumo I/O floor: read and set every vehicle, no law, no log"}.get(
                  k, f"sumo-platoon, default log ({k})"),
             fmt(cpu[k], 2), fmt(wall[k], 2), fmt(ratios(cpu[k], cpu["cacc"])), fmt(ratios(wall[k], wall["cacc"]))]
            for k in kinds]
    rep.table(f"Logged run: the paper scenario (100 vehicles, 4500 steps, detectors off), median of {repeat}",
              ["kind", "CPU [s]", "wall [s]", "CPU / CACC", "wall / CACC"], rows,
              "Measured inside the process from the scenario to the summary (SUMO's side: preparing the same route "
              "file and stepping it); the package's own imports are outside.")
    rep.data["logged"] = {"cpu": cpu, "wall": wall}
    b = "before" in cpu
    rep.goal("logged paper run / SUMO's CACC (CPU)", "<= 1.5", fmt(ratios(cpu["before"], cpu["cacc"])) if b else "-",
             fmt(ratios(cpu["after"], cpu["cacc"])), spread(ratios(cpu["after"], cpu["cacc"]))[0] <= 1.5)


def part_many(rep: Report, versions: list, work: Path, steps: int, repeat: int, platoons: int = 100,
              size: int = 50) -> None:
    """Many platoons with SUMO's own traffic, per step (CPU), against the I/O floor of the same vehicles."""
    folder = work / "many"
    folder.mkdir()
    scen = many_platoons(folder, steps, platoons, size)
    kinds = ["floor"] + [v.name for v in versions]
    cpu = {k: [] for k in kinds}
    for r in range(repeat):
        for k in kinds:
            version = next((v for v in versions if v.name == k), versions[0])
            res = child("controlled" if k != "floor" else "floor", scen, folder / f"{k}{r}", steps, version=version)
            cpu[k].append(res["step_cpu_seconds"])
            shutil.rmtree(folder / f"{k}{r}", ignore_errors=True)
    per_platoon = {k: [(a - f) / platoons * 1e6 for a, f in zip(cpu[k], cpu["floor"])] for k in kinds}
    rows = [[k, fmt([c * 1e3 for c in cpu[k]], 2), fmt(ratios(cpu[k], cpu["floor"])),
             fmt(per_platoon[k], 1) if k != "floor" else "-"] for k in kinds]
    rep.table(f"Many platoons: {platoons} platoons of {size} on 4 lanes, 500 vehicles of SUMO's own on a fifth, "
              f"no log, {steps} steps, median of {repeat}",
              ["kind", "CPU [ms/step]", "CPU / I/O floor", "beyond the floor, per platoon [us/step]"], rows,
              "The I/O floor reads odometer and speed and sets the speed of every platoon vehicle, with the same "
              "SUMO traffic.")
    rep.data["many"] = cpu
    b = "before" in cpu
    rep.goal(f"{platoons} platoons of {size} / I/O floor (CPU per step)", "<= 1.2",
             fmt(ratios(cpu["before"], cpu["floor"])) if b else "-", fmt(ratios(cpu["after"], cpu["floor"])),
             spread(ratios(cpu["after"], cpu["floor"]))[0] <= 1.2)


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
            ours = res["ours_before"] + res["ours_after"]
            data[(v.name, n)] = res
            rows.append([v.name, f"{n:,}", f"{ours:.2f}", f"{ours / n * 1e6:.0f}", f"{res['sumo_load']:.2f}",
                         f"{res['sumo_insert']:.2f}", f"{res['sumo_insert'] / n ** 2 * 1e9:.1f}"])
    rep.table("Set-up by platoon size (one lane; from the prepared scenario to the first control step)",
              ["version", "vehicles", "ours [s]", "ours per vehicle [us]", "SUMO loading [s]",
               "SUMO's insertion [s]", "insertion / n^2 [ns]"], rows,
              "SUMO inserts each vehicle after scanning every vehicle already on its lane "
              "(MSLane::getFollowersOnConsecutive), so its first step grows with the square of a platoon on one "
              "lane; ours is the preparation in Python, before and after SUMO's part.")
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
PARTS = ("whole", "startup", "stages", "memory", "step", "logged", "many", "setup")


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 repetitions, fewer steps and smaller set-ups (a few "
                                                          "minutes instead of about half an hour)")
    ap.add_argument("--baseline", default="main", help="git revision to measure beside the working tree "
                                                        "('none': the working tree alone)")
    ap.add_argument("--repeat", type=int, help="repetitions of each comparison (default 7, --quick 3)")
    ap.add_argument("--only", default=",".join(PARTS), help=f"comma-separated parts: {', '.join(PARTS)}, sweep")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000], help="platoon sizes of the step part")
    ap.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    ap.add_argument("--markdown", type=Path, help="write the tables between the bench markers of this file")
    args = ap.parse_args(argv)
    parts = set(args.only.split(","))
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
        ref = None
        if parts & {"whole", "startup", "memory"}:
            ref = part_whole(rep, versions, work, repeat) if "whole" in parts else None
        if "startup" in parts:
            if ref is None:
                ref = work / "whole-reference"
                process(run_command(versions[0], WORKZONE, ref), env=versions[0].env(), cwd=ROOT)
            part_startup(rep, versions, work, repeat, ref)
        if "stages" in parts:
            part_stages(rep, versions, work, max(3, repeat // 2))
        if "memory" in parts:
            part_memory(rep, versions, work, 300 if args.quick else 900, ref)
        if "step" in parts:
            part_step(rep, versions, work, args.sizes, 300 if args.quick else 600, repeat)
        if "logged" in parts:
            part_logged(rep, versions, work, repeat)
        if "many" in parts:
            part_many(rep, versions, work, 30 if args.quick else 100, repeat)
        if "setup" in parts:
            part_setup(rep, versions, work, [1000, 5000, 10000] if args.quick else [1000, 5000, 10000, 20000])
        if "sweep" in parts:
            part_sweep(rep, versions, work)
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

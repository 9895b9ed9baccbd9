"""Benchmark of sumo-platoon against SUMO itself, printed as ratios measured in one run.

    python tools/bench.py [--sizes 100 1000 5000] [--steps 300] [--repeat 3] [--only step,paper,memory,sweep]

1. per-step cost of the controlled loop for N platoon vehicles against
   (a) SUMO stepping the same vehicles with no control and (b) the libsumo
   input/output floor (read odometer and speed, set speed, every vehicle, no law);
2. the paper scenario's wall time against the same scenario driven by SUMO's own CACC model;
3. peak memory (max RSS) of a 5000-vehicle run with full logging, at two run lengths;
4. a 16-case sweep with 2 workers against the same cases one after another.

Every measurement runs in a fresh child process (one libsumo per process);
the machine's load (``os.getloadavg``) is printed before and after, since
other work on the machine skews every figure.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORKZONE = ROOT / "scenarios" / "workzone.toml"


# --- scenarios -----------------------------------------------------------------
def long_platoon(folder: Path, n: int, steps: int, full_log: bool) -> Path:
    """A one-lane road with a 20 -> 10 m/s drop, long enough for n vehicles at T = 1 s on the target curve."""
    leader = 20.0 * n + 100.0
    up = leader + 800.0   # the 500 m ramp starts 300 m ahead of the leader
    nodes = folder / "road.nod.xml"
    edges = folder / "road.edg.xml"
    nodes.write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{up}" y="0"/>'
                     f'<node id="c" x="{up + 3000}" y="0"/><node id="d" x="{up + 4000}" y="0"/></nodes>\n')
    edges.write_text('<edges><edge id="up" from="a" to="b" numLanes="1" speed="20"/>'
                     '<edge id="zone" from="b" to="c" numLanes="1" speed="10"/>'
                     '<edge id="down" from="c" to="d" numLanes="1" speed="20"/></edges>\n')
    log = "" if full_log else "vehicles = []\nparquet = false\n"
    path = folder / f"platoon{n}{'_logged' if full_log else ''}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {(steps + 1) * 0.1:.1f}
[network]
nodes = "{nodes.name}"
edges = "{edges.name}"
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


# --- child measurements (each in its own process) ---------------------------------
def _started(scenario: Path, out: Path):
    from sumo_platoon.sumo.kernel import SumoKernel
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.command import sumo_command
    from sumo_platoon.sumo.prepare import prepare

    sc = load_scenario(scenario)
    p = prepare(sc, out)
    kernel = SumoKernel("libsumo")
    kernel.start(sumo_command(p))
    kernel.step()  # inserts the platoon
    return sc, p, kernel


def child_bare(scenario: Path, out: Path, steps: int) -> dict:
    """SUMO stepping the platoon with its own car-following model, nothing else."""
    _, p, kernel = _started(scenario, out)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        kernel.step()
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    kernel.close()
    return {"step_seconds": dt / steps, "step_cpu_seconds": dc / steps, "vehicles": len(p.platoons[0].ids)}


def child_floor(scenario: Path, out: Path, steps: int) -> dict:
    """The libsumo I/O floor: read odometer and speed, set speed, for every vehicle, no law."""
    from collections import deque

    import numpy as np

    _, p, kernel = _started(scenario, out)
    kernel.take_control(p.platoons[0].ids)  # same speed mode as the controlled loop
    v = kernel.hot  # the cheapest per-vehicle calls the backend offers (libsumo's compiled ones)
    ids = list(p.platoons[0].ids)
    n = len(ids)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        dist = np.fromiter(map(v.getDistance, ids), float, n)  # noqa: F841 (read, not used)
        speed = np.fromiter(map(v.getSpeed, ids), float, n)
        deque(map(v.setSpeed, ids, speed.tolist()), maxlen=0)
        kernel.step()
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    kernel.close()
    return {"step_seconds": dt / steps, "step_cpu_seconds": dc / steps, "vehicles": n}


def child_controlled(scenario: Path, out: Path, steps: int) -> dict:
    """The whole sumo-platoon loop (read, law, stats, optional logging, apply, step)."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.run import run_scenario

    s = run_scenario(load_scenario(scenario), out, progress=False)
    assert s["status"] == "completed" and s["steps"] == steps, (s["status"], s["steps"], s.get("cause"))
    return {"step_seconds": s["step_seconds"], "step_cpu_seconds": s["loop_cpu_seconds"] / s["steps"],
            "vehicles": s["vehicles"], "wall_seconds": s["wall_seconds"],
            "trajectory_rows": s["trajectory_rows"], "collisions": s["collisions"]}


#: Logging variants of the paper run.
LOGGING = {"full": {}, "parquet": {"output.csv": False}, "none": {"output.vehicles": [], "output.parquet": False}}
#: The paper runs compare the control loop with SUMO's model: no detectors on either side.
NO_DETECTORS = {"detectors.enabled": False}


def child_paper(scenario: Path, out: Path, logging: str, model: str = "paper") -> dict:
    """A whole sumo-platoon run; ``model`` other than "paper" is one of SUMO's (issue 4's models)."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.run import run_scenario

    t0, c0 = time.perf_counter(), time.process_time()
    over = LOGGING[logging] | NO_DETECTORS | ({"controller.model": model} if model != "paper" else {})
    s = run_scenario(load_scenario(scenario, over), out, progress=False)
    return {"wall_seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
            "status": s["status"], "steps": s["steps"]}


def child_cacc(scenario: Path, out: Path, fcd: bool = False) -> dict:
    """The same scenario, route file and SUMO options, the platoon driven by SUMO's CACC (tau = T).

    With ``fcd`` SUMO also writes every vehicle's state every step (``--fcd-output``), the
    counterpart of our trajectory log.
    """
    from sumo_platoon.sumo.kernel import SumoKernel
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.command import sumo_command
    from sumo_platoon.sumo.prepare import prepare

    t0, c0 = time.perf_counter(), time.process_time()
    sc = load_scenario(scenario, NO_DETECTORS)
    p = prepare(sc, out)
    text = p.routes_path.read_text()
    T = sc.platoon.time_headway
    cacc = (f'<vType id="platoon_type" carFollowModel="CACC" tau="{T}" length="{sc.platoon.vehicle_length}" '
            f'minGap="0" accel="2.6" decel="4.5" emergencyDecel="9" speedFactor="1" speedDev="0" sigma="0"/>')
    p.routes_path.write_text(re.sub(r"<vType [^>]*/>", cacc, text, count=1))
    kernel = SumoKernel("libsumo")
    kernel.start(sumo_command(p) + (["--fcd-output", str(out / "fcd.xml")] if fcd else []))
    end = float(sc.simulation.end)
    steps = 0
    while kernel.time() < end - 0.05:
        kernel.step()
        steps += 1
    kernel.close()
    return {"wall_seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0, "steps": steps}


def child_main(kind: str, args: list[str]) -> None:
    sys.path.insert(0, str(ROOT))
    scenario, out = Path(args[0]), Path(args[1])
    if kind == "bare":
        res = child_bare(scenario, out, int(args[2]))
    elif kind == "floor":
        res = child_floor(scenario, out, int(args[2]))
    elif kind == "controlled":
        res = child_controlled(scenario, out, int(args[2]))
    elif kind == "paper":
        res = child_paper(scenario, out, args[2], args[3] if len(args) > 3 else "paper")
    elif kind == "cacc":
        res = child_cacc(scenario, out, len(args) > 2 and args[2] == "fcd")
    else:
        raise SystemExit(f"unknown child {kind}")
    # the process's peak resident memory, libsumo included (kB on Linux)
    res["max_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps(res))


# --- parent ---------------------------------------------------------------------
def child(kind: str, *args) -> dict:
    """Run one measurement in a fresh process and return its result (with its own max RSS)."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "_child", kind, *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise RuntimeError(f"bench child {kind} failed:\n{proc.stderr[-2000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"


def med(values):
    return statistics.median(values), min(values), max(values)


def fmt_ms(values) -> str:
    m, lo, hi = med([v * 1e3 for v in values])
    return f"{m:.3f}" + (f" [{lo:.3f}-{hi:.3f}]" if len(values) > 1 else "")


def bench_steps(work: Path, sizes, steps: int, repeat: int) -> dict:
    print(f"\n1. per-step cost [ms], {steps} steps, median of {repeat} runs [min-max]: wall clock, then CPU time"
          " of the run's process (less sensitive to other work on the machine)")
    kinds = ["bare", "floor", "controlled", "logged"]
    names = {"bare": "bare SUMO", "floor": "I/O floor", "controlled": "controlled", "logged": "controlled+log"}
    results = {}
    for n in sizes:
        folder = work / f"n{n}"
        folder.mkdir()
        plain = long_platoon(folder, n, steps, full_log=False)
        logged = long_platoon(folder, n, steps, full_log=True)
        wall = {k: [] for k in kinds}
        cpu = {k: [] for k in kinds}
        for r in range(repeat):  # interleaved, so slow phases of the machine hit every kind
            for k in kinds:
                scen = logged if k == "logged" else plain
                res = child("controlled" if k in ("controlled", "logged") else k, scen, folder / f"{k}{r}", steps)
                wall[k].append(res["step_seconds"])
                cpu[k].append(res["step_cpu_seconds"])
                shutil.rmtree(folder / f"{k}{r}", ignore_errors=True)
        results[n] = {"wall": wall, "cpu": cpu}
        print(f"  N = {n}")
        for label, t in (("wall", wall), ("cpu ", cpu)):
            m = {k: statistics.median(v) for k, v in t.items()}
            print(f"    {label}  " + "  ".join(f"{names[k]} {fmt_ms(t[k])}" for k in kinds))
            print(f"          controlled/floor {m['controlled'] / m['floor']:.3f}  controlled/bare "
                  f"{m['controlled'] / m['bare']:.3f}  logged/floor {m['logged'] / m['floor']:.3f}  logged/bare "
                  f"{m['logged'] / m['bare']:.3f}   (per vehicle: bare {m['bare'] / n * 1e6:.2f} us, floor "
                  f"{m['floor'] / n * 1e6:.2f} us, controlled {m['controlled'] / n * 1e6:.2f} us)")
    return results


def bench_paper(work: Path, repeat: int) -> dict:
    print(f"\n2. paper scenario ({WORKZONE.name}, 100 vehicles, 4500 steps, detectors off), whole run, "
          f"median of {repeat}")
    kinds = {"full": "sumo-platoon, CSV+Parquet log", "parquet": "Parquet-only log", "none": "no trajectories",
             "cacc": "SUMO CACC (tau = T)", "cacc_fcd": "CACC + fcd-output", "cacc_run": "sumo-platoon run, model cacc"}
    wall = {k: [] for k in kinds}
    cpu = {k: [] for k in kinds}
    for r in range(repeat):
        for k in kinds:
            if k == "cacc_run":  # the plugin's own run folder (CSV + Parquet log), SUMO's CACC driving
                res = child("paper", WORKZONE, work / f"{k}{r}", "full", "cacc")
            elif k.startswith("cacc"):
                res = child("cacc", WORKZONE, work / f"{k}{r}", "fcd" if k == "cacc_fcd" else "plain")
            else:
                res = child("paper", WORKZONE, work / f"paper-{k}{r}", k)
            wall[k].append(res["wall_seconds"])
            cpu[k].append(res["cpu_seconds"])
    for label, t in (("wall", wall), ("cpu ", cpu)):
        m = {k: statistics.median(v) for k, v in t.items()}
        print(f"  {label}  " + "   ".join(f"{kinds[k]} {m[k]:.2f} s" for k in kinds))
        print("        paper / CACC: " + "   ".join(f"{kinds[k]} {m[k] / m['cacc']:.3f}" for k in kinds
                                             if not k.startswith("cacc"))
              + f"   |  with trajectories on both sides: CSV+Parquet log / CACC + fcd-output "
                f"{m['full'] / m['cacc_fcd']:.3f}, / sumo-platoon run with model cacc {m['full'] / m['cacc_run']:.3f}")
    return {"wall": wall, "cpu": cpu}


def bench_memory(work: Path, steps_short: int, steps_long: int) -> dict:
    print("\n3. peak memory (max RSS of the run's process), full logging to CSV and Parquet")
    rows = []
    for n, steps in ((1000, steps_short), (5000, steps_short), (5000, steps_long)):
        folder = work / f"mem{n}_{steps}"
        folder.mkdir()
        scen = long_platoon(folder, n, steps, full_log=True)
        res = child("controlled", scen, folder / "run", steps)
        rows.append((n, steps, res["max_rss_mib"], res["trajectory_rows"], res["wall_seconds"]))
        size = sum(f.stat().st_size for f in (folder / "run").glob("trajectories.*")) / 2**20
        print(f"  N = {n:5d}, {steps:5d} steps: max RSS {res['max_rss_mib']:7.1f} MiB  "
              f"({res['trajectory_rows']:,} rows logged, {size:.0f} MiB of trajectories, {res['wall_seconds']:.1f} s)")
        shutil.rmtree(folder, ignore_errors=True)
    (_, s1, r1, *_), (_, s2, r2, *_) = rows[1], rows[2]
    print(f"  5000 vehicles: {s2 / s1:.0f}x the steps -> {r2 / r1:.3f}x the memory; "
          f"5x the vehicles -> {rows[1][2] / rows[0][2]:.2f}x the memory")
    return {"rows": rows}


def bench_sweep(work: Path) -> dict:
    print("\n4. a 16-case sweep of the paper scenario (60 s each), 2 workers against 1")
    sweep = work / "sweep.toml"
    sweep.write_text(f'scenario = "{WORKZONE}"\n[set]\nsimulation.end = 60.0\ndetectors.enabled = false\n[grid]\n'
                     'platoon.time_headway = [0.9, 1.0, 1.1, 1.2]\nprofile.ramp_length = [400.0, 500.0, 600.0, 700.0]\n')
    t = {}
    for workers in (1, 2):
        out = work / f"sweep{workers}"
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "sumo_platoon", "sweep", str(sweep), "--out", str(out),
                               "--workers", str(workers), "--no-progress"], cwd=ROOT, capture_output=True, text=True)
        t[workers] = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(proc.stdout + proc.stderr)
    print(f"  serial (1 worker) {t[1]:.1f} s   2 workers {t[2]:.1f} s   2 workers / serial = {t[2] / t[1]:.3f}")
    return t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 5000])
    ap.add_argument("--steps", type=int, default=300, help="control steps per per-step measurement")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of the per-step and paper measurements")
    ap.add_argument("--memory-steps", type=int, nargs=2, default=[300, 900], metavar=("SHORT", "LONG"))
    ap.add_argument("--only", default="step,paper,memory,sweep", help="comma-separated parts to run")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    parts = set(args.only.split(","))
    print(f"sumo-platoon bench: {load()}")
    results = {}
    with tempfile.TemporaryDirectory(prefix="sumo-platoon-bench-") as tmp:
        work = Path(tmp)
        if "step" in parts:
            results["step"] = bench_steps(work, args.sizes, args.steps, args.repeat)
        if "paper" in parts:
            results["paper"] = bench_paper(work, args.repeat)
        if "memory" in parts:
            results["memory"] = bench_memory(work, *args.memory_steps)
        if "sweep" in parts:
            results["sweep"] = bench_sweep(work)
    print(f"\nafter: {load()}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "_child":
        child_main(sys.argv[2], sys.argv[3:])
    else:
        sys.exit(main())

"""The parts of the bench: each measures one goal, as ratios of interleaved pairs."""
from __future__ import annotations

import json
import shlex
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from harness import (ROOT, Report, WORKZONE, child, fmt, folder_mib, measured, missing_note, of, process, ratios,
                     run_command, spread, version_named)
from scenarios import cacc_routes, long_platoon, many_platoons, motorway_hour, sliding_pool, takeover_road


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
    kinds = [v.name for v in versions] + ["iorun", "iorunlog", "cacc"]

    def measure(k, r):
        out = work / f"logged-{k}{r}"
        res = child(k if k in ("cacc", "iorun", "iorunlog") else "paper", WORKZONE, out,
                    version=version_named(versions, k))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    cpu = {k: of(res[k], "cpu_seconds") for k in kinds}
    wall = {k: of(res[k], "wall_seconds") for k in kinds}
    rows = [[{"cacc": "SUMO's CACC (tau = T), no output",
              "iorun": "libsumo I/O floor: read and set every vehicle, no law, no log",
              "iorunlog": "the I/O floor and the log's 14 columns written with pyarrow alone"}.get(
                  k, f"sumo-platoon, default log ({k})"),
             fmt(cpu[k], 2), fmt(wall[k], 2), fmt(ratios(cpu[k], cpu["iorun"])), fmt(ratios(cpu[k], cpu["cacc"]))]
            for k in kinds]
    rep.table(f"Logged run: the paper scenario (100 vehicles, 4500 steps, detectors off), median of {repeat}",
              ["kind", "CPU [s]", "wall [s]", "CPU / I/O floor", "CPU / CACC"], rows,
              "Measured inside the process from the scenario to the summary (the floor and SUMO's side: preparing "
              "the same route file and stepping it); the package's own imports are outside.  The floor with the log "
              "writes each step's rows with the log's columns and Parquet settings, computed with the fewest array "
              "operations (no law: accel 0, one mode, one edge).")
    rep.data["logged"] = {"cpu": cpu, "wall": wall}
    b = "before" in cpu
    rep.ratio_goal("logged paper run / its libsumo I/O floor (CPU)", 1.25, ratios(cpu["after"], cpu["iorun"]),
                   ratios(cpu["before"], cpu["iorun"]) if b else None, floor=ratios(cpu["iorunlog"], cpu["iorun"]))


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
    kinds = ["floor", "floor + features' calls"] + [v.name for v in versions]
    floors = {"floor": "trafficfloor", "floor + features' calls": "trafficcalls"}

    def measure(k, r):
        out = folder / f"{r}-{k.split()[-1]}"
        res = child(floors.get(k, "traffic"), scen, out, version=version_named(versions, k))
        shutil.rmtree(out, ignore_errors=True)
        return res

    res = measured(kinds, repeat, measure)
    kinds = [k for k in kinds if k in res and k != "missing"]
    cpu = {k: of(res[k], "step_cpu_seconds") for k in kinds}
    rows = [[k, fmt([c * 1e3 for c in cpu[k]], 3), fmt(ratios(cpu[k], cpu["floor"])),
             fmt([r["vehicle_steps"] / r["steps"] for r in res[k]], 0), fmt(of(res[k], "automated"), 0)]
            for k in kinds]
    minutes = seconds / 60
    calls = cpu["floor + features' calls"]
    budget = [(1.3 * f - c) * 1e3 for f, c in zip(cpu["floor"], calls)]
    beyond = [(a - c) * 1e3 for a, c in zip(cpu["after"], calls)]
    rep.data["traffic_beyond_calls_ms"] = {"goal_leaves": budget, "after": beyond}
    rep.table(f"Automated vehicles in traffic: {minutes:g} min of motorway demand (5000 cars/h, 3 lanes, 5 km with a "
              f"1 km zone at 80 km/h), every car automated, no log, median of {repeat}",
              ["kind", "CPU [ms/step]", "CPU / floor", "vehicles driven per step", "vehicles taken over"], rows,
              "The floor takes each departing vehicle over (speed mode 25, lane-change mode 1621), then reads every "
              "vehicle's odometer, speed and leader (getLeader, 150 m) and sets its speed to v_d at its place, "
              "each step.  The floor + features' calls also reads each vehicle's lane and route and, behind a leader, "
              "SUMO's safe speed (getFollowSpeed): the calls that lane moves, per-route v_d and the tau that lane "
              "changers see make, with none of our Python.  Of the goal's 1.3 x floor, those calls leave "
              f"{fmt(budget, 3)} ms a step for all else ours does; ours spends {fmt(beyond, 3)} ms a step beyond "
              "them." + missing_note(res, versions))
    rep.data["traffic"] = cpu
    rep.ratio_goal(f"{minutes:g} min of automated motorway traffic / read-and-set floor (CPU per step)", 1.3,
                   ratios(cpu["after"], cpu["floor"]), ratios(cpu["before"], cpu["floor"]) if "before" in cpu else None,
                   floor=ratios(calls, cpu["floor"]))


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
              "of a one-step run.  The python row is the floor of any Python program driving SUMO through libsumo.  "
              "A version with the network cache (c98320b on) takes its network from the cache after its first run "
              "(docs/getting-started.md#the-network-cache).")
    rep.data["startup"] = wall
    rep.goal("start-up beyond sumo's own [s]", "<= 0.3", fmt(beyond["before"], 2) if "before" in beyond else "-",
             fmt(beyond["after"], 2), spread(beyond["after"])[0] <= 0.3, fmt(beyond["floor"], 2))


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



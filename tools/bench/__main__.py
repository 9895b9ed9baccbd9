"""Benchmark of sumo-platoon against SUMO itself and against an earlier version, as ratios measured in one run.

A package of parts: ``scenarios`` (the roads and platoons each measurement writes), ``children`` (each
measurement, in a process of its own), ``harness`` (versions, processes, ratios, the report), ``parts`` and
``breakdown`` (the parts below), ``simpla`` (SUMO's own platoon manager as a peer).

    python tools/bench [--quick] [--baseline REV] [--repeat N] [--only PARTS] [--markdown docs/performance.md]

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
- ``simpla``     SUMO's simpla as a peer on scenarios/motorway_mixed.toml's network and demand (30 % platooning),
                 whole processes, and where the time of our run there goes (``peer``);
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
import shlex
import sys
import tempfile
import time
from pathlib import Path

from breakdown import part_breakdown
from children import child_main
from harness import (GOAL_HEAD, MARK_BEGIN, MARK_END, ROOT, Report, Version, WORKZONE, baseline_version, current_version,
                     load, machine, process, run_command)
from peer import part_simpla
from parts import (part_logged, part_many, part_membership, part_memory, part_setup, part_stages, part_startup,
                   part_step, part_sweep, part_takeover, part_traffic, part_whole)


# --- main ------------------------------------------------------------------------------------------
PARTS = ("whole", "breakdown", "stages", "step", "logged", "membership", "traffic", "takeover", "startup", "memory",
         "many", "setup", "simpla")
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
    if "simpla" in parts:
        part_simpla(rep, versions, work, repeat)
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
    command = "python tools/bench " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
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
    rep.table("Goals", GOAL_HEAD, rep.goals)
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

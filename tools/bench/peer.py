"""SUMO's simpla as a peer: scenarios/motorway_mixed.toml's network and demand, 30 % of the cars platooning.

Whole processes, interleaved: ``sumo-platoon run`` with its default log and with the automated vehicles' log
off, simpla over libsumo at its default control rate (1 s) and at 0.1 s (``simpla_run.py`` with
``simpla_peer/``: the demand with 30 % connected cars, CACC vTypes with tau 1 s, platoons of at most 10), the
read-and-set floor of those cars over libsumo (``mixed_floor.py``), and plain ``sumo`` on the same network and
demand without control.  The ratios are those of each repetition's pair.
Then where the time of ``sumo-platoon run`` goes on that scenario, stage by stage (the ``stages`` child).
"""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from harness import BENCH, ROOT, Report, child, fmt, measured, process, ratios, run_command, version_named
from parts import STAGE_ROWS

MIXED = ROOT / "scenarios" / "motorway_mixed.toml"
#: The simpla table's row of the read-and-set floor (mixed_floor.py)
FLOOR = "read-and-set floor over libsumo: no law, no log"
PEER = BENCH / "simpla_peer"
#: SUMO's options of the physics both sides share (those of the run's own command line)
SHARED = ["--time-to-teleport", "-1", "--collision.action", "warn", "--collision.mingap-factor", "0",
          "--collision.check-junctions", "true", "--no-step-log", "true", "--no-warnings", "true"]


def simpla_command(net: Path, rate: float | None) -> tuple[list, dict]:
    """The simpla process and its environment (SUMO_HOME, and simpla on PYTHONPATH from the wheel's tools)."""
    import sumo

    home = sumo.SUMO_HOME
    cmd = [sys.executable, str(BENCH / "simpla_run.py"), *_peer_demand(net), "--simpla", str(PEER / "simpla.cfg.xml"),
           "--until", "900"] + ([] if rate is None else ["--control-rate", repr(rate)])
    return cmd, dict(os.environ, SUMO_HOME=home, PYTHONPATH=os.path.join(home, "tools"))


def _peer_demand(net: Path) -> list:
    """SUMO's arguments of the peer's runs: the network, simpla's demand, the shared physics."""
    return ["-n", str(net), "-r", str(PEER / "motorway_mixed.rou.xml"), "--step-length", "0.1", "--seed", "7",
            "--end", "900", *SHARED]


def floor_command(net: Path) -> list:
    """The read-and-set floor of the connected cars over libsumo (``mixed_floor.py``): no law, no log."""
    return [sys.executable, str(BENCH / "mixed_floor.py"), *_peer_demand(net), "--until", "900"]


def plain_command(net: Path) -> list:
    from sumo_platoon.sumo.prepare.network import sumo_binary

    return [sumo_binary("sumo"), "-n", str(net), "-r", str(ROOT / "scenarios" / "traffic" / "motorway3_demand.rou.xml"),
            "--step-length", "0.1", "--seed", "7", "--end", "900", *SHARED]


def part_simpla(rep: Report, versions: list, work: Path, repeat: int) -> None:
    """The whole-process wall time of ours and simpla's on motorway_mixed, and where ours goes."""
    ref = work / "simpla-ref"
    after = versions[0]
    process(run_command(after, MIXED, ref, "--force"), env=after.env(), cwd=ROOT)
    net = ref / "network.net.xml"
    kinds = {"simpla": simpla_command(net, None), "simpla, control rate 0.1 s": simpla_command(net, 0.1),
             FLOOR: (floor_command(net), None),
             "plain sumo, no control": (plain_command(net), None)}
    for v in versions:
        kinds[f"sumo-platoon run ({v.name})"] = (run_command(v, MIXED, work / f"mixed-{v.name}", "--force"), v.env())
        kinds[f"sumo-platoon run, log off ({v.name})"] = (
            run_command(v, MIXED, work / f"mixed-nolog-{v.name}", "--force", "--set", "automation.log=false"),
            v.env())

    def measure(kind, r):
        cmd, env = kinds[kind]
        return process(cmd, env=env, cwd=ROOT)

    res = measured(list(kinds), repeat, measure)
    wall = {k: [t["wall"] for t in res[k]] for k in kinds}
    rows = [[k, fmt(wall[k], 2, " s"), fmt(ratios(wall[k], wall["simpla"]), 3)] for k in kinds]
    rep.table(f"simpla as a peer: scenarios/motorway_mixed.toml (30 % automated), whole process, median of {repeat}",
              ["run", "wall time", "/ simpla"], rows,
              "Interleaved; a ratio is the median of each repetition's pair, with the smallest and largest.  "
              "simpla runs over libsumo with CACC vTypes (tau 1 s), platoons of at most 10, on the network ours "
              "built (tools/bench/simpla_peer); ours builds it with netconvert, or a version with the network cache "
              "(c98320b on) takes it from there after its first run (docs/getting-started.md#the-network-cache).  "
              "The read-and-set floor (tools/bench/mixed_floor.py) takes the connected cars over as they depart and "
              "each step reads their odometer, speed and leader and sets their speed: what any per-step controller "
              "of those cars in Python over libsumo pays, with no law and no log.")
    ours = ratios(wall[f"sumo-platoon run ({after.name})"], wall["simpla"])
    rep.ratio_goal("sumo-platoon run / simpla, motorway_mixed, whole process", 1.0, ours,
                   floor=ratios(wall[FLOOR], wall["simpla"]))
    rep.data["simpla"] = {k: res[k] for k in kinds}
    part_mixed_stages(rep, versions, work, max(3, repeat // 2))


def part_mixed_stages(rep: Report, versions: list, work: Path, repeat: int) -> None:
    """Where the time of ``sumo-platoon run scenarios/motorway_mixed.toml`` goes (netconvert timed apart)."""
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.prepare.network import sumo_binary

    def measure(k, r):
        out = work / f"mixed-stages-{k}"
        shutil.rmtree(out, ignore_errors=True)
        return child("stages", MIXED, out, version=version_named(versions, k))

    res = measured([v.name for v in versions], repeat, measure)
    names = [v.name for v in versions if v.name in res]
    net = load_scenario(MIXED).network
    convert = [process([sumo_binary("netconvert"), "--node-files", str(MIXED.parent / net.nodes), "--edge-files",
                        str(MIXED.parent / net.edges), "--output-file", str(work / "mixed.net.xml"),
                        "--no-warnings", "true"], cwd=ROOT)["wall"] for _ in range(repeat)]
    rows = [[label] + [fmt([get(t) for t in res[k]], 3) for k in names] for label, get in STAGE_ROWS]
    rows.append(["of prepare: netconvert alone (the same network, its own process)"]
                + [fmt(convert, 3)] * len(names))
    rep.table(f"Where the time of sumo-platoon run scenarios/motorway_mixed.toml goes, seconds, median of {repeat}",
              ["stage (wall time)"] + names, rows,
              "As the stages part, on the mixed motorway: start-up (python, imports, the scenario, the folder), "
              "prepare (netconvert among it), SUMO's load and insertion, the loop's three stages, the outputs.")
    rep.data["mixed_stages"] = res | {"netconvert": convert}

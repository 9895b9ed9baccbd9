"""The detector check of a scenario's platoon driven by SUMO's Krauss model instead of the paper's law.

    python tools/krauss_validation.py SCENARIO --out DIR [--tau S] [--min-gap M] [--set KEY=VALUE ...]

The same platoon (same network, vehicles, initial state, detectors) is
inserted, but nobody controls it: every vehicle drives with SUMO's Krauss
car-following model (``sigma = 0``, ``tau`` = the scenario's T unless given,
``minGap`` 0 m unless given, SUMO's default accel 2.6 and decel 4.5 m/s^2),
whose desired speed is the lane limit (a step, not the ramp v_d).  Krauss keeps
a bumper-to-bumper gap of about tau*v + minGap, so the tool validates twice:

* ``validation.csv``: against the paper's prediction (q = 1/T, front-to-front spacing T*v);
* ``validation_bumper.csv``: against q = v/(s0 + L + T v) with s0 = minGap, L the vehicle length.

Only SUMO runs (no TraCI), so this takes about as long as a plain SUMO run.
A stop-gap until ``[controller] model`` offers SUMO's own models; the run
folder is also readable by ``sumo-platoon validate``.
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pandas as pd  # noqa: E402

from sumo_platoon.analysis.validation import format_table  # noqa: E402
from sumo_platoon.cli import overrides_from_args  # noqa: E402
from sumo_platoon.io.files import write_csv, write_json  # noqa: E402
from sumo_platoon.scenario import Scenario, ScenarioError, load_scenario  # noqa: E402
from sumo_platoon.sumo.command import sumo_command  # noqa: E402
from sumo_platoon.sumo.detectors import OUTPUT_PRECISION, place_detectors, validate_run, write_detector_files  # noqa: E402
from sumo_platoon.sumo.prepare import prepare  # noqa: E402


def krauss_vtype(length: float, tau: float, min_gap: float) -> str:
    return (f'<vType id="platoon_type" carFollowModel="Krauss" length="{length}" minGap="{min_gap}" '
            f'tau="{tau}" accel="2.6" decel="4.5" emergencyDecel="9.0" sigma="0" speedFactor="1.0" '
            f'speedDev="0.0" maxSpeed="100.0"/>')


def run(sc: Scenario, out: Path, tau: float | None, min_gap: float) -> int:
    p = prepare(sc, out)
    pl, first = sc.platoon, p.platoons[0]
    tau = float(pl.time_headway) if tau is None else tau
    routes = p.routes_path.read_text(encoding="utf-8")
    routes = re.sub(r"<vType [^>]*/>", krauss_vtype(pl.vehicle_length, tau, min_gap), routes, count=1)
    p.routes_path.write_text(routes, encoding="utf-8")
    dets = place_detectors(sc.detectors, pl, first.geometry, first.profile, float(first.x0[0]), sc.source)
    add = write_detector_files(out, dets, first.ids, first.x0)
    write_csv(out / "profile.csv", pd.DataFrame({"x": first.profile.knots_x, "v_desired": first.profile.knots_v}))
    cmd = sumo_command(p) + ["--additional-files", str(add), "--precision", str(OUTPUT_PRECISION)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"SUMO failed: {proc.stderr.strip()[-500:]}", file=sys.stderr)
        return 1
    end = float(sc.simulation.end)
    summary = {"status": "completed", "model": "Krauss", "tau": tau, "min_gap": min_gap,
               "time_end": end - float(sc.simulation.step_length), "sumo_command": cmd}
    results = {}
    # bumper first: each validation writes validation.csv, the paper's one is kept under that name;
    # the prediction follows [controller] spacing_policy: "standstill" is the bumper policy s0 + L + T v
    for name, policy, s0 in (("validation_bumper.csv", "standstill", min_gap), ("validation.csv", "paper", 0.0)):
        controller = dataclasses.replace(sc.controller, spacing_policy=policy, standstill_distance=s0)
        write_json(out / "scenario.json", dataclasses.replace(sc, controller=controller).to_dict())
        table, entries = validate_run(out, summary)
        if name != "validation.csv":
            shutil.move(out / "validation.csv", out / name)
        results[policy] = (table, entries)
        label = ("the paper's q = 1/T, k = 1/(T v_d)" if policy == "paper"
                 else f"q = v/(s0 + L + T v), s0 = {s0:g} m, L = {pl.vehicle_length:g} m")
        print(f"Krauss (tau = {tau:g} s, minGap = {min_gap:g} m) against {label} ({name}):")
        print(format_table(table))
    summary["validation"] = results["paper"][1]
    summary["validation_bumper"] = results["standstill"][1]
    write_json(out / "summary.json", summary)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--out", required=True)
    ap.add_argument("--tau", type=float, help="Krauss tau [s] (default: the scenario's T)")
    ap.add_argument("--min-gap", type=float, default=0.0, help="Krauss minGap [m] (default 0)")
    ap.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key")
    args = ap.parse_args(argv)
    args.step_length = args.end = None
    try:
        sc = load_scenario(args.scenario, overrides_from_args(args))
        return run(sc, Path(args.out), args.tau, args.min_gap)
    except ScenarioError as exc:
        for line in exc.problems:
            print(f"error: {line}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

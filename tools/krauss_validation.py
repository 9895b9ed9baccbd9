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
import re
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pandas as pd  # noqa: E402

from sumo_platoon.cli import _overrides  # noqa: E402
from sumo_platoon.detectors import place_detectors, validate_run, write_detector_files, OUTPUT_PRECISION  # noqa: E402
from sumo_platoon.outputs import write_csv, write_json  # noqa: E402
from sumo_platoon.scenario import ScenarioError, load_scenario  # noqa: E402
from sumo_platoon.simulation import prepare, sumo_command  # noqa: E402
from sumo_platoon.validation import format_table  # noqa: E402


def krauss_vtype(length: float, tau: float, min_gap: float) -> str:
    return (f'<vType id="platoon_type" carFollowModel="Krauss" length="{length}" minGap="{min_gap}" '
            f'tau="{tau}" accel="2.6" decel="4.5" emergencyDecel="9.0" sigma="0" speedFactor="1.0" '
            f'speedDev="0.0" maxSpeed="100.0"/>')


def run(sc: dict, out: Path, tau: float | None, min_gap: float) -> int:
    p = prepare(sc, out)
    pl = sc["platoon"]
    tau = float(pl["time_headway"]) if tau is None else tau
    routes = p.routes_path.read_text(encoding="utf-8")
    routes = re.sub(r"<vType [^>]*/>", krauss_vtype(pl["vehicle_length"], tau, min_gap), routes, count=1)
    p.routes_path.write_text(routes, encoding="utf-8")
    dets = place_detectors(sc, p.geometry, p.profile, float(p.x0[0]))
    add = write_detector_files(out, dets, p.ids, p.x0)
    write_csv(out / "profile.csv", pd.DataFrame({"x": p.profile.knots_x, "v_desired": p.profile.knots_v}))
    cmd = sumo_command(p) + ["--additional-files", str(add), "--precision", str(OUTPUT_PRECISION)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"SUMO failed: {proc.stderr.strip()[-500:]}", file=sys.stderr)
        return 1
    end = float(sc["simulation"]["end"])
    summary = {"status": "completed", "model": "Krauss", "tau": tau, "min_gap": min_gap,
               "time_end": end - float(sc["simulation"]["step_length"]), "sumo_command": cmd}
    results = {}
    # bumper first: each validation writes validation.csv, the paper's one is kept under that name
    for name, policy, s0 in (("validation_bumper.csv", "bumper", min_gap), ("validation.csv", "front_to_front", 0.0)):
        sc["detectors"]["spacing_policy"], sc["detectors"]["standstill_gap"] = policy, s0
        write_json(out / "scenario.json", sc)
        table, entries = validate_run(out, summary)
        if name != "validation.csv":
            shutil.move(out / "validation.csv", out / name)
        results[policy] = (table, entries)
        label = ("the paper's q = 1/T, k = 1/(T v_d)" if policy == "front_to_front"
                 else f"q = v/(s0 + L + T v), s0 = {s0:g} m, L = {pl['vehicle_length']:g} m")
        print(f"Krauss (tau = {tau:g} s, minGap = {min_gap:g} m) against {label} ({name}):")
        print(format_table(table))
    summary["validation"] = results["front_to_front"][1]
    summary["validation_bumper"] = results["bumper"][1]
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
        sc = load_scenario(args.scenario, _overrides(args))
        return run(sc, Path(args.out), args.tau, args.min_gap)
    except ScenarioError as exc:
        for line in exc.problems:
            print(f"error: {line}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

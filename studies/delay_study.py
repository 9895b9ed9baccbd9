#!/usr/bin/env python3
"""The paper's scenarios 1 and 2 under the delays of real vehicles, with and without compensation and V2V.

    python studies/delay_study.py --out runs/delay_study [--workers 2] [--markdown docs/generated/delay-study.md]

Every run has the actuator lag 0.5 s, the limits +2.5 / -6 m/s^2 and the sensor noise 0.1 m / 0.05 m/s of
issue 16, and a sensor delay of 0.1, 0.2 or 0.3 s.  The law acts on the measurements (``none``), on the
predicted present (``predictor``), with the predecessor's commands over V2V at 10 Hz and 0.1 s latency
(``v2v``), and with 20 % of those messages lost in bursts of 3 (``v2v 20% loss``).  Each run is one case of a
``sumo-platoon sweep``; the table gives collisions, the followers' headway band (scenario 1: the whole run;
scenario 2: after t0 + 20 s, once vehicle 3's start is gone), its largest distance from T, and the share of
steps whose prediction rested on received messages.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from _study import ROOT, run_variants
from sumo_platoon.io.trajectories import read_trajectories

REALISM = {"actuator.lag": 0.5, "actuator.max_accel": 2.5, "actuator.max_decel": 6.0, "sensor.gap_noise": 0.1,
           "sensor.speed_noise": 0.05, "detectors.enabled": False, "output.csv": False}
VARIANTS = {
    "none": {},
    "predictor": {"sensor.compensation": "predictor"},
    "v2v": {"sensor.compensation": "predictor", "v2v.enabled": True},
    "v2v 20% loss": {"sensor.compensation": "predictor", "v2v.enabled": True, "v2v.loss_rate": 0.2,
                     "v2v.burst_length": 3.0},
}
SCENARIOS = {"scenario 1": ("workzone.toml", 0.0), "scenario 2": ("workzone_perturbed.toml", 20.0)}
DELAYS = (0.1, 0.2, 0.3)


def settings():
    for label, (name, t_from) in SCENARIOS.items():
        for delay in DELAYS:
            for variant, extra in VARIANTS.items():
                yield label, name, t_from, delay, variant, REALISM | {"sensor.delay": delay} | extra


def id_of(setting) -> tuple:
    """A setting's scenario, delay and variant."""
    return setting[0], setting[3], setting[4]


def measure(run_dir: Path, t_from: float) -> dict:
    summary = json.loads((run_dir / "summary.json").read_text())
    until = (summary.get("metrics_until") or {}).get("time", float("inf"))
    traj = read_trajectories(run_dir)
    t0 = float(traj["time"].min())
    h = traj[(traj["time"] >= t0 + t_from) & (traj["time"] <= until) & traj["headway"].notna()]["headway"]
    followers = traj[traj["index"] > 1]
    v2v = float((followers["estimate"] == "v2v").mean()) if "estimate" in traj.columns else 0.0
    lo, hi = float(h.min()), float(h.max())
    return {"collisions": int(summary["collisions"]), "headway_min_s": lo, "headway_max_s": hi,
            "worst_from_T_pct": 100 * max(1 - lo, hi - 1), "v2v_share": v2v,
            "first_collision_s": None if until == float("inf") else until}


def markdown(table: pd.DataFrame) -> str:
    lines = ["| scenario | delay [s] | law acts on | collisions | headway band [s] | worst distance from T | "
             "steps on V2V |", "|---|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        band = f"[{r['headway_min_s']:.4f}, {r['headway_max_s']:.4f}]"
        if r["collisions"]:
            band += f" (up to t = {r['first_collision_s']:.1f} s)"
        lines.append(f"| {r['scenario']} | {r['delay']:g} | {r['variant']} | {r['collisions']} | {band} | "
                     f"{r['worst_from_T_pct']:.1f} % | {100 * r['v2v_share']:.0f} % |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--markdown", type=Path, help="also write the table here")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    rows, folders = [], {}
    for name in dict.fromkeys(s[1] for s in settings()):
        cases = [s for s in settings() if s[1] == name]
        done = run_variants(ROOT / "scenarios" / name, [c[5] for c in cases], out, Path(name).stem, args.workers)
        folders |= {id_of(c): run for c, run in zip(cases, done)}
    for setting in settings():
        label, _, t_from, delay, variant, _ = setting
        if folders[id_of(setting)] is not None:   # a case that never ran is reported by run_variants
            rows.append({"scenario": label, "delay": delay, "variant": variant} | measure(folders[id_of(setting)],
                                                                                         t_from))
    table = pd.DataFrame(rows)
    table.to_csv(out / "delay_study.csv", index=False)
    text = markdown(table)
    (out / "delay_study.md").write_text(text, encoding="utf-8")
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

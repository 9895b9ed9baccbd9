"""Real automated vehicles in mixed traffic: scenarios/motorway_mixed.toml at share 0.5, ideal against realistic.

The realistic vehicles sense with a delay of 0.2 s and act on the predictor's present, hear the member ahead over
V2V that loses messages in bursts (a member without messages keeps head_headway on its radar, as a CACC falls
back to ACC), and their actuator lags by 0.5 s.  The ideal ones sense, talk and act exactly.  Each runs with
``--seeds`` SUMO seeds, as the cases of one sweep.  The table gives both kinds' safety (collisions, the smallest
gap, the hardest braking, the safety cap's steps, the measures of docs/safety.md) and platoons (formed, joins,
splits, cut-ins, the largest, the median lifetime, the member-steps on the radar): the median over the seeds,
and the worst.

    python studies/traffic_realism.py --out runs/traffic_realism [--seeds 3]
        [--markdown docs/generated/automation-realism.md]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from _study import ROOT, run_variants, summary_of

MIXED = ROOT / "scenarios" / "motorway_mixed.toml"
REALISTIC = {"sensor.delay": 0.2, "sensor.compensation": "predictor", "v2v.enabled": True, "v2v.loss_rate": 0.1,
             "v2v.burst_length": 5.0, "actuator.lag": 0.5}
VEHICLES = {"ideal": {}, "realistic": REALISTIC}

def _safety(summary: dict, name: str) -> float:
    """One of the run's safety figures (summary.json's ``safety``, docs/safety.md); NaN where it has none."""
    value = (summary.get("safety") or {}).get(name)
    return float("nan") if value is None else float(value)


#: (row, how it is read from a summary, format, the worst over seeds: max or min)
ROWS = [
    ("runs completed", lambda s: s["status"] == "completed", "sum", None),
    ("collisions, any vehicle", lambda s: s["collisions"], "d", np.nanmax),
    ("smallest gap behind a vehicle [m]", lambda s: s["min_gap"], ".2f", np.nanmin),
    ("hardest braking [m/s^2]", lambda s: s["automation"]["hardest_braking"], ".2f", np.nanmax),
    ("vehicle-steps the safety cap acted", lambda s: s["automation"]["safety_capped_steps"], ".0f", np.nanmax),
    ("smallest time gap [s]", lambda s: _safety(s, "time_gap_min_s"), ".2f", np.nanmin),
    ("vehicle-time below a 0.8 s time gap [%]", lambda s: 100 * _safety(s, "share_time_gap_below_0_8"), ".2f",
     np.nanmax),
    ("smallest TTC [s]", lambda s: _safety(s, "ttc_min_s"), ".2f", np.nanmin),
    ("largest DRAC [m/s^2]", lambda s: _safety(s, "drac_max_mps2"), ".2f", np.nanmax),
    ("vehicle-time below RSS's safe distance [%]", lambda s: 100 * _safety(s, "share_rss_violation"), ".2f",
     np.nanmax),
    ("automated vehicles", lambda s: s["automation"]["vehicles"], ".0f", None),
    ("platoons of two or more formed", lambda s: s["automation"]["platoons_formed"], ".0f", None),
    ("joins / splits", lambda s: f"{s['automation']['joins']} / {s['automation']['splits']}", None, None),
    ("cut-ins", lambda s: s["automation"]["cut_ins"], ".0f", np.nanmax),
    ("largest platoon", lambda s: s["automation"]["largest_platoon"], ".0f", None),
    ("median platoon lifetime [s]", lambda s: s["automation"]["lifetime_median"], ".1f", np.nanmin),
    ("member-steps on the radar (V2V missing)", lambda s: s["automation"].get("v2v_degraded_steps", 0), ".0f",
     np.nanmax),
]


def cell(values: list, fmt: str | None, worst) -> str:
    if fmt == "sum":
        return f"{sum(bool(v) for v in values)} of {len(values)}"
    if fmt is None:
        return "; ".join(str(v) for v in values)
    median = float(np.nanmedian(values)) if not np.all(np.isnan(np.asarray(values, dtype=float))) else float("nan")
    text = format(median, fmt if fmt != "d" else ".0f")
    if np.all(np.isnan(np.asarray(values, dtype=float))):
        return "-"
    return text + (f" ({format(worst(values), fmt if fmt != 'd' else '.0f')})" if worst is not None else "")


def table(summaries: dict) -> str:
    names = list(summaries)
    lines = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, get, fmt, worst in ROWS:
        lines.append(f"| {label} | " + " | ".join(cell([get(s) for s in summaries[n]], fmt, worst)
                                                  for n in names) + " |")
    seeds = len(next(iter(summaries.values())))
    return "\n".join(lines) + (f"\n\n*{seeds} SUMO seeds each: the median, and in brackets the worst "
                               "(the largest, or the smallest gap and lifetime); joins / splits per seed.*\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder of the sweep and its run folders")
    ap.add_argument("--seeds", type=int, default=3, help="SUMO seeds per kind of vehicle (7, 8, ...)")
    ap.add_argument("--workers", type=int, help="runs at once (default: the machine's cores)")
    ap.add_argument("--markdown", type=Path, help="also write the table to this file")
    args = ap.parse_args(argv)
    variants = [dict(kind, **{"automation.share": 0.5, "simulation.seed": 7 + k})
                for kind in VEHICLES.values() for k in range(args.seeds)]
    folders = run_variants(MIXED, variants, args.out, "mixed", args.workers)
    if any(f is None for f in folders):
        raise SystemExit("a run failed: see above")
    summaries = {name: [summary_of(f) for f in folders[j * args.seeds:(j + 1) * args.seeds]]
                 for j, name in enumerate(VEHICLES)}
    text = table(summaries)
    print(text)
    if args.markdown:
        args.markdown.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

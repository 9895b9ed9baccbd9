"""Flow-density plot of a run's detector readings over the predicted steady-state curve.

    python tools/flow_density.py RUN_DIR [RUN_DIR ...] [--out FILE.png]

For each run folder (with ``validation.csv`` and ``detectors.csv``): the
validated reading of every loop (E1) and area detector (E2) as a large marker,
SUMO's aggregation intervals inside each detector's window as small dots, and
the predicted curve of the run's spacing policy between the lowest and
highest v_d: the paper's q = 1/T (a flat line, whatever the density) and,
for the bumper policy, q = (1 - k (s0 + L)) / T.  Needs matplotlib (the
``figures`` extra).  Writes ``flow_density.png`` into each run folder unless
``--out`` names one file for all; ``--bumper S0`` adds the bumper policy's
line (for a Krauss run of ``tools/krauss_validation.py``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from sumo_platoon.validation import steady_density, steady_flow  # noqa: E402


def predicted_curve(sc: dict, v_min: float, v_max: float, points: int = 100):
    """(density [veh/km], flow [veh/h]) along the steady states from v_min to v_max."""
    v = np.linspace(v_min, v_max, points)
    T = float(sc["platoon"]["time_headway"])
    cfg = sc["detectors"]
    args = (T, cfg["spacing_policy"], float(cfg["standstill_gap"]), float(sc["platoon"]["vehicle_length"]))
    return steady_density(v, *args) * 1000.0, steady_flow(v, *args) * 3600.0


def draw(ax, run_dir: Path, label: str | None = None):
    sc = json.loads((run_dir / "scenario.json").read_text(encoding="utf-8"))
    table = pd.read_csv(run_dir / "validation.csv")
    intervals = pd.read_csv(run_dir / "detectors.csv")
    profile = pd.read_csv(run_dir / "profile.csv")
    k, q = predicted_curve(sc, profile["v_desired"].min(), profile["v_desired"].max())
    name = label or run_dir.name
    ax.plot(k, q, "-", lw=2, label=f"{name}: predicted ({sc['detectors']['spacing_policy']})")
    for r in table.itertuples():
        if not (np.isfinite(r.window_begin) and np.isfinite(r.window_end)):
            continue
        iv = intervals[(intervals["detector"] == r.detector) & (intervals["begin"] >= r.window_begin)
                       & (intervals["end"] <= r.window_end)]
        ax.plot(iv["density"], iv["flow"], ".", ms=3, alpha=0.3, color="grey")
    for kind, marker in (("E1", "o"), ("E2", "s")):
        sub = table[table["kind"] == kind]
        ax.plot(sub["density"], sub["flow"], marker, ms=8, mfc="none", mew=1.5,
                label=f"{name}: {kind} {'loops' if kind == 'E1' else 'area detectors'}")
        for r in sub.itertuples():
            if np.isfinite(r.density) and np.isfinite(r.flow):
                ax.annotate(r.label, (r.density, r.flow), textcoords="offset points", xytext=(4, 4), fontsize=7)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, help="one figure with every run (default: one per run folder)")
    ap.add_argument("--bumper", type=float, metavar="S0",
                    help="also draw q = (1 - k (s0 + L)) / T, the bumper spacing policy with standstill gap S0 [m]")
    args = ap.parse_args(argv)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("error: the flow-density plot needs matplotlib: pip install 'sumo_platoon[figures]'", file=sys.stderr)
        return 2
    for d in args.run_dirs:
        if not (d / "validation.csv").is_file():
            print(f"error: {d}: no validation.csv (run with [detectors] enabled, or sumo-platoon validate)",
                  file=sys.stderr)
            return 2
    groups = [args.run_dirs] if args.out else [[d] for d in args.run_dirs]
    for group in groups:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for d in group:
            draw(ax, d)
        if args.bumper is not None:
            sc = json.loads((group[0] / "scenario.json").read_text(encoding="utf-8"))
            sc["detectors"] |= {"spacing_policy": "bumper", "standstill_gap": args.bumper}
            v = pd.read_csv(group[0] / "profile.csv")["v_desired"]
            k, q = predicted_curve(sc, 0.5 * v.min(), v.max())
            ax.plot(k, q, "--", lw=1.5, color="black",
                    label=f"predicted, bumper policy s0 = {args.bumper:g} m, L = {sc['platoon']['vehicle_length']:g} m")
        ax.set_xlabel("density k [veh/km]")
        ax.set_ylabel("flow q [veh/h]")
        ax.set_ylim(bottom=0)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        ax.set_title("flow-density: SUMO detectors against the steady state")
        out = args.out or group[0] / "flow_density.png"
        fig.tight_layout()
        fig.savefig(out, dpi=120)
        plt.close(fig)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

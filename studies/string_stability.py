"""Peak errors along the platoon after a perturbation: table, amplification ratios, plot.

    python studies/string_stability.py RUN_DIR [--baseline RUN_DIR] [--from 0]

With ``--baseline`` (the same scenario without the perturbation, same step)
the baseline's errors are subtracted sample by sample, so the peaks are the
perturbation's own.  Writes ``string_stability.csv`` and
``string_stability.png`` into RUN_DIR.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from sumo_platoon.analysis.string_stability import amplification, peak_errors
from sumo_platoon.io.trajectories import read_trajectories


def read(run_dir: Path) -> pd.DataFrame:
    return read_trajectories(run_dir)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--baseline", type=Path)
    ap.add_argument("--from", dest="t_from", type=float, default=None, help="ignore samples before this time [s]")
    args = ap.parse_args(argv)
    base = read(args.baseline) if args.baseline else None
    peaks = peak_errors(read(args.run), args.t_from, base)
    amp = amplification(peaks)
    table = peaks.merge(amp[["index", "ratio"]], on="index")
    table.to_csv(args.run / "string_stability.csv", index=False)
    with pd.option_context("display.max_rows", 20):
        print(table.to_string(index=False, max_rows=20))
    r = table.loc[table["peak_delta"] > 1e-9, "ratio"].dropna()
    print(f"amplification ratio peak_delta(i)/peak_delta(i-1): max {r.max():.4g}, median {r.median():.4g}, "
          f"vehicles with ratio > 1: {int((r > 1).sum())} of {len(r)}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.semilogy(table["index"], table["peak_e1"], label="peak |e1| [m/s]")
    ax1.semilogy(table["index"], table["peak_e2"], label="peak |e2| [m]")
    ax1.semilogy(table["index"], table["peak_delta"], "k.", ms=3, label="peak delta")
    ax1.set_ylabel("peak error")
    ax1.legend()
    ax2.plot(table["index"], table["ratio"], ".-")
    ax2.axhline(1.0, color="grey", lw=0.8)
    ax2.set_xlabel("vehicle index (1 = leader)")
    ax2.set_ylabel("peak_delta(i) / peak_delta(i-1)")
    fig.suptitle(f"string stability: {args.run.name}" + (" (baseline subtracted)" if base is not None else ""))
    fig.tight_layout()
    fig.savefig(args.run / "string_stability.png", dpi=120)
    print(f"wrote {args.run / 'string_stability.csv'} and {args.run / 'string_stability.png'}")


if __name__ == "__main__":
    main()

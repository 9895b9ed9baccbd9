#!/usr/bin/env python3
"""Do two run folders hold the same run? Trajectories, per-vehicle figures and detector checks compared.

    python tools/same_runs.py BEFORE AFTER [--atol 1e-9]
    python tools/same_runs.py BEFORE_ROOT AFTER_ROOT --tree    # every run folder below BEFORE_ROOT

A refactor must not change what a run computes: this compares every numeric column of
``trajectories`` (Parquet or CSV), ``vehicles.csv`` and ``validation.csv`` row by row, the text
columns exactly, and the summary's figures (timings and paths left out). It prints the largest
difference of each file and exits 1 if any exceeds ``--atol``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

#: summary.json entries that differ between two runs of the same scenario by nature.
VOLATILE = {"package_version", "wall_seconds", "loop_seconds", "step_seconds", "loop_cpu_seconds", "sumo_command", "stages"}


def _frame(run: Path, name: str) -> pd.DataFrame | None:
    if name == "trajectories":
        if (run / "trajectories.parquet").is_file():
            return pd.read_parquet(run / "trajectories.parquet")
        name = "trajectories.csv"
    path = run / name
    return pd.read_csv(path) if path.is_file() else None


def compare_frames(a: pd.DataFrame, b: pd.DataFrame) -> tuple[float, str]:
    """Largest absolute difference over the numeric columns; a text saying what else differs."""
    if list(a.columns) != list(b.columns):
        return np.inf, f"columns differ: {sorted(set(a.columns) ^ set(b.columns))}"
    if len(a) != len(b):
        return np.inf, f"{len(a)} rows against {len(b)}"
    worst, notes = 0.0, []
    for c in a.columns:
        x, y = a[c], b[c]
        if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
            xv, yv = x.to_numpy(dtype=float), y.to_numpy(dtype=float)
            same_nan = np.isnan(xv) == np.isnan(yv)
            if not same_nan.all():
                notes.append(f"{c}: missing values differ in {int((~same_nan).sum())} rows")
                worst = np.inf
                continue
            both = ~np.isnan(xv)
            if both.any():
                with np.errstate(invalid="ignore"):
                    d = np.abs(xv[both] - yv[both])
                d = np.where(np.isinf(xv[both]) & (xv[both] == yv[both]), 0.0, d)
                worst = max(worst, float(np.nanmax(d)) if d.size else 0.0)
        elif not (x.astype(str).to_numpy() == y.astype(str).to_numpy()).all():
            notes.append(f"{c}: text differs")
            worst = np.inf
    return worst, "; ".join(notes)


def _figures(obj, prefix=""):
    """Flatten a summary into (key, number or text) pairs, leaving the volatile entries out."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k not in VOLATILE:
                yield from _figures(v, f"{prefix}{k}.")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _figures(v, f"{prefix}{i}.")
    else:
        yield prefix[:-1], obj


def compare_runs(a: Path, b: Path, atol: float) -> list[str]:
    """Lines describing the differences (empty: the same run)."""
    bad = []
    for name in ("trajectories", "vehicles.csv", "validation.csv", "passages.csv"):
        fa, fb = _frame(a, name), _frame(b, name)
        if fa is None and fb is None:
            continue
        if (fa is None) != (fb is None):
            bad.append(f"{name}: only in one folder")
            continue
        gained = [c for c in fb.columns if c not in fa.columns]
        if gained and set(fa.columns) <= set(fb.columns):   # columns a newer version adds, as for the summary
            print(f"  {name} gains {', '.join(gained)}")
            fb = fb[list(fa.columns)]
        worst, note = compare_frames(fa, fb)
        print(f"  {name:<16} rows {len(fa):>8}  max |diff| {worst:.3g}" + (f"  ({note})" if note else ""))
        if worst > atol or note:
            bad.append(f"{name}: max |diff| {worst:.3g}" + (f" ({note})" if note else ""))
    sa = dict(_figures(json.loads((a / "summary.json").read_text())))
    sb = dict(_figures(json.loads((b / "summary.json").read_text())))
    added = sorted(set(sb) - set(sa))
    if added:   # entries a newer version adds are not a change of what the run computed
        print(f"  summary gains {', '.join(added)}")
    for k in sorted(set(sa)):
        va, vb = sa.get(k, "<missing>"), sb.get(k, "<missing>")
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)) and not isinstance(va, bool):
            if abs(va - vb) > atol * max(1.0, abs(va)):
                bad.append(f"summary {k}: {va} against {vb}")
        elif va != vb:
            bad.append(f"summary {k}: {va!r} against {vb!r}")
    return bad


def run_folders(root: Path) -> list[Path]:
    return sorted(p.parent.relative_to(root) for p in root.rglob("summary.json"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--atol", type=float, default=1e-9)
    ap.add_argument("--tree", action="store_true", help="compare every run folder below the two roots")
    args = ap.parse_args(argv)
    pairs = [(args.before / r, args.after / r) for r in run_folders(args.before)] if args.tree \
        else [(args.before, args.after)]
    failed = 0
    for a, b in pairs:
        print(f"{a} <> {b}")
        if not (b / "summary.json").is_file():
            print("  missing in the second tree")
            failed += 1
            continue
        bad = compare_runs(a, b, args.atol)
        for line in bad:
            print(f"  DIFFERS {line}")
        print("  same" if not bad else f"  {len(bad)} difference(s)")
        failed += bool(bad)
    print(f"{len(pairs) - failed} of {len(pairs)} run folders agree to {args.atol:g}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

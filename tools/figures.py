#!/usr/bin/env python3
"""The figures of one or more run folders: ``sumo-platoon plot`` for each (kept for old command lines).

Usage: python tools/figures.py RUN_DIR [RUN_DIR ...] [--vehicles 10,20,...] [--out DIR] [--bumper S0]

``--out DIR`` writes each run's figures into DIR/<run folder's name>/.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sumo_platoon.cli import main as cli  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders")
    ap.add_argument("--vehicles", help="comma-separated vehicle indices (default 10, 20, ...)")
    ap.add_argument("--out", type=Path, help="write the figures under this folder instead of into each run folder")
    ap.add_argument("--bumper", help="flow-density: the standstill policy's line for this s0 [m]")
    args = ap.parse_args(argv)
    for run in args.runs:
        extra = (["--vehicles", args.vehicles] if args.vehicles else []) \
            + (["--out", str(args.out / run.name)] if args.out else []) \
            + (["--bumper", args.bumper] if args.bumper else [])
        status = cli(["plot", str(run), *extra])
        if status:
            return status
    return 0


if __name__ == "__main__":
    sys.exit(main())

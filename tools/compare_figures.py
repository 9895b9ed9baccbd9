#!/usr/bin/env python3
"""The figures of a comparison folder: ``sumo-platoon plot COMPARE_DIR`` (kept for old command lines).

    python tools/compare_figures.py COMPARE_DIR

Each model's figures go into its run folder, the last vehicle of every model (``last_vehicle.png``)
and every model's detector readings (``flow_density_models.png``) into COMPARE_DIR.
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sumo_platoon.cli import main as cli  # noqa: E402

if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1].startswith("-"):
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        sys.exit(2)
    sys.exit(cli(["plot", sys.argv[1]]))

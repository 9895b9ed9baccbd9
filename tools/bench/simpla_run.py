"""SUMO's simpla over libsumo, as a whole process: ``python tools/bench/simpla_run.py SUMO_ARGS... --simpla CFG
--until END [--control-rate S]``.

libsumo stands in for traci (simpla imports ``traci``); simpla itself comes from the eclipse-sumo wheel's tools,
which the bench puts on PYTHONPATH (with SUMO_HOME) for this process.  The simulation runs to its end.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import libsumo

sys.modules["traci"] = libsumo   # simpla drives SUMO through whatever "traci" is


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--simpla", type=Path, required=True, help="simpla's configuration file")
    ap.add_argument("--control-rate", type=float, help="override simpla's controlRate [s]")
    ap.add_argument("--until", type=float, required=True, help="SUMO time to stop at [s]")
    args, sumo_args = ap.parse_known_args(argv)
    import simpla

    config = args.simpla
    with tempfile.TemporaryDirectory() as tmp:
        if args.control_rate is not None:
            text = config.read_text().replace('<controlRate value="1.0"/>',
                                              f'<controlRate value="{args.control_rate}"/>')
            config = Path(tmp) / "simpla.cfg.xml"
            config.write_text(text)
        libsumo.start(["sumo", *sumo_args])
        simpla.load(str(config))
        step = libsumo.simulation.getDeltaT()
        while libsumo.simulation.getTime() < args.until - step / 2:
            libsumo.simulationStep()
        simpla.stop()
        libsumo.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

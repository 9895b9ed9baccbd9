"""One scenario run in a child process: libsumo allows one simulation per process.

Comparisons (one run per model), sweeps (one run per case, locally or on a
Dask worker) and the equilibrium measurement all run scenarios this way.
:func:`run_child` writes a spec file, starts ``python -m
sumo_platoon.sumo.child_entry SPEC`` and waits; the child runs the scenario
into the spec's run folder and writes ``result.json`` beside the spec.

A spec is a dict with:

- ``scenario``: a scenario file, with ``overrides`` (dotted keys) applied, or
  ``scenario_data``: a scenario as a dict (checked like a file), with ``source``
  naming it in messages;
- ``out_dir``: the run folder;
- ``hooks``: names of :data:`sumo_platoon.sumo.hooks.HOOKS` (omitted: the default hooks).

The result is ``{"status": ..., "exit": ..., "error": ...}``: the run's status
(``completed``, ``collision``, ...), ``scenario_error`` for a mistake in the
scenario, ``error`` when the run raised or the process died.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from ..io.files import write_json

#: The module the child process runs.
ENTRY = "sumo_platoon.sumo.child_entry"


def _package_root() -> str:
    return str(Path(__file__).resolve().parents[2])


def run_child(spec: dict, spec_path: Path) -> dict:
    """Run ``spec`` in a fresh Python process and return its result (never raises for a failed run)."""
    spec_path = Path(spec_path)
    spec_path.parent.mkdir(parents=True, exist_ok=True)
    result_path = spec_path.with_name("result.json")
    if result_path.exists():
        result_path.unlink()
    write_json(spec_path, spec)
    env = dict(os.environ)
    # the child finds this package even where it is not installed (a Dask worker on a shared folder)
    env["PYTHONPATH"] = os.pathsep.join([_package_root()] + [p for p in [env.get("PYTHONPATH")] if p])
    proc = subprocess.run([sys.executable, "-m", ENTRY, str(spec_path)], env=env, capture_output=True, text=True)
    try:
        return json.loads(result_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        tail = (proc.stderr or proc.stdout).strip().splitlines()
        return {"status": "error", "exit": proc.returncode,
                "error": f"the run's process exited with status {proc.returncode}: "
                         f"{tail[-1] if tail else 'no output'}"}

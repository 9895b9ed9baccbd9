"""SUMO networks built: netconvert run on plain nodes and edges, and SUMO's programs found.

Reading a ``.net.xml`` and the route coordinate are :mod:`sumo_platoon.sumo.route.network`.
"""
from __future__ import annotations

import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ...io.files import signals_deferred
from ..route.network import NetworkError


def sumo_binary(name: str) -> str:
    """Path of a SUMO program (``sumo``, ``netconvert``...) from the eclipse-sumo wheel.

    Falls back on ``$SUMO_HOME/bin`` and the ``PATH``.
    """
    try:
        import sumo  # the eclipse-sumo wheel

        path = Path(sumo.SUMO_HOME) / "bin" / name
        if path.exists():
            return str(path)
    except ImportError:
        pass
    home = os.environ.get("SUMO_HOME")
    if home and (Path(home) / "bin" / name).exists():
        return str(Path(home) / "bin" / name)
    from shutil import which

    found = which(name)
    if not found:
        raise NetworkError(f"SUMO program '{name}' not found: install eclipse-sumo")
    return found


def build_network(nodes: Path, edges: Path, out: Path, extra_args=()) -> Path:
    """Run netconvert on plain nodes/edges XML; return the written ``.net.xml``.

    The plain edges are checked first (netconvert drops an edge with a speed
    <= 0 without a word).  netconvert's own error lines are in the error.  If
    netconvert fails or is stopped (a signal ends it with the command), no
    half-written network is left behind.
    """
    out = Path(out)
    problems = check_plain_edges(Path(edges))
    if problems:
        raise NetworkError("; ".join(problems))
    cmd = [sumo_binary("netconvert"), "--node-files", str(nodes), "--edge-files", str(edges),
           "--output-file", str(out), "--no-warnings", "true", *extra_args]
    proc = None
    try:
        with signals_deferred():   # a signal inside Popen itself would leave netconvert running on its own
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        stdout, stderr = proc.communicate()
    except BaseException:   # a signal (the command stops): netconvert stops with it
        if proc is not None:
            proc.kill()
            proc.wait()
        out.unlink(missing_ok=True)
        raise
    if proc.returncode != 0 or not out.exists():
        out.unlink(missing_ok=True)
        raise NetworkError(f"netconvert failed on {nodes} / {edges}: {tool_errors(stderr or stdout)}")
    return out


def tool_errors(output: str, most: int = 3) -> str:
    """A SUMO tool's reasons: its ``Error:`` lines (the first ``most``), else its last line."""
    lines = [ln.strip() for ln in (output or "").splitlines() if ln.strip()]
    errors = [ln[len("Error:"):].strip().rstrip(".") for ln in lines if ln.startswith("Error:")]
    if errors:
        more = f" (and {len(errors) - most} more)" if len(errors) > most else ""
        return "; ".join(errors[:most]) + more
    return lines[-1] if lines else "no output"


def check_plain_edges(path: Path) -> list[str]:
    """Problems of a plain edges file that netconvert would not report: speeds that are not > 0."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return []   # netconvert says what is wrong with the file itself
    problems = []
    for el in root.iter():
        if el.tag not in ("edge", "lane", "type") or el.get("speed") is None:
            continue
        what = f"edge '{el.get('id')}'" if el.tag == "edge" else f"{el.tag} {el.get('index') or el.get('id')!r}"
        try:
            speed = float(el.get("speed"))
        except ValueError:
            speed = float("nan")
        if not (speed > 0 and np.isfinite(speed)):
            problems.append(f"{path.name}: {what}: speed must be a number > 0 [m/s], got {el.get('speed')!r}")
    return problems

"""SUMO networks built: netconvert run on plain nodes and edges (or taken from the network cache), and SUMO's
programs found.

Reading a ``.net.xml`` and the route coordinate are :mod:`sumo_platoon.sumo.route.network`.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ...io.files import OutputError, signals_deferred, write_bytes, write_with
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


#: The environment variable that says where built networks are kept: a folder, or ``off`` for none.  Unset: the
#: user's cache folder (``$XDG_CACHE_HOME/sumo-platoon/networks``, else ``~/.cache/sumo-platoon/networks``).
CACHE_ENV = "SUMO_PLATOON_CACHE"
#: [bytes] the most the cache holds: beyond it, the networks used longest ago are removed when one is kept.
CACHE_LIMIT = 512 * 2**20


def network_cache() -> Path | None:
    """The folder built networks are kept in (None: ``SUMO_PLATOON_CACHE=off``)."""
    value = os.environ.get(CACHE_ENV, "").strip()
    if value.lower() == "off":
        return None
    if value:
        return Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME", "").strip()
    if not base:
        try:
            base = Path.home() / ".cache"
        except (RuntimeError, KeyError):   # no home folder to be found: no cache
            return None
    return Path(base) / "sumo-platoon" / "networks"


def _cache_key(netconvert: str, nodes: Path, edges: Path, options: tuple) -> str:
    """What a network depends on: the netconvert program (its path, size and time), both files' bytes, the
    options.  The SHA-256 of them, as hex."""
    program = Path(netconvert).stat()
    digest = hashlib.sha256()
    for part in (f"{netconvert}\0{program.st_size}\0{program.st_mtime_ns}".encode(), nodes.read_bytes(),
                 edges.read_bytes(), "\0".join(options).encode()):
        digest.update(len(part).to_bytes(8, "little"))
        digest.update(part)
    return digest.hexdigest()


#: Where netconvert's own header (its date, its input and output paths) ends and the network begins.
_NET_START = b"<net "


def _kept_network(kept: Path, nodes: Path, edges: Path) -> bytes | None:
    """A kept network with a header naming this build's files (None: not kept, or not a whole network)."""
    try:
        body = kept.read_bytes()
    except OSError:
        return None
    if not (body.startswith(_NET_START) and body.rstrip().endswith(b"</net>")):
        return None
    said = (f"netconvert's network of {nodes} and {edges}, kept by sumo-platoon ({CACHE_ENV}={kept.parent}) "
            "from an earlier build of the same files").replace("--", "- -")   # "--" may not be in an XML comment
    return f'<?xml version="1.0" encoding="UTF-8"?>\n\n<!-- {said} -->\n\n'.encode() + body


def _keep_network(built: Path, kept: Path) -> None:
    """Keep a built network's body (from ``<net`` on) in the cache; a cache that cannot be written is no cache."""
    data = built.read_bytes()
    start = data.find(_NET_START)
    if start < 0:
        return
    try:
        kept.parent.mkdir(parents=True, exist_ok=True)
        write_with(kept, lambda tmp: tmp.write_bytes(data[start:]))
        _trim_cache(kept.parent, CACHE_LIMIT)
    except (OSError, OutputError):
        pass


def _trim_cache(folder: Path, limit: int) -> None:
    """Remove the networks used longest ago (their files' modification time: a network taken is touched) until the
    cache holds at most ``limit`` bytes."""
    kept = []
    for path in folder.glob("*.net.xml"):
        try:
            st = path.stat()
        except OSError:   # removed by another process meanwhile
            continue
        kept.append((st.st_mtime_ns, st.st_size, path))
    total = sum(size for _, size, _ in kept)
    for _, size, path in sorted(kept):
        if total <= limit:
            break
        path.unlink(missing_ok=True)
        total -= size


def build_network(nodes: Path, edges: Path, out: Path, extra_args=()) -> Path:
    """Run netconvert on plain nodes/edges XML; return the written ``.net.xml``.

    The plain edges are checked first (netconvert drops an edge with a speed
    <= 0 without a word).  netconvert's own error lines are in the error.  If
    netconvert fails or is stopped (a signal ends it with the command), no
    half-written network is left behind.

    A network built once from the same files, options and netconvert is taken from the network cache
    (:func:`network_cache`) instead: the same bytes from ``<net`` on, under a header that says so.
    """
    out, nodes, edges = Path(out), Path(nodes), Path(edges)
    problems = check_plain_edges(edges)
    if problems:
        raise NetworkError("; ".join(problems))
    netconvert = sumo_binary("netconvert")
    options = ("--no-warnings", "true", *map(str, extra_args))
    cache = network_cache()
    kept = None
    if cache is not None:
        try:
            kept = cache / f"{_cache_key(netconvert, nodes, edges, options)}.net.xml"
        except OSError:   # a file that cannot be read: no cache, netconvert says why
            pass
    if kept is not None:
        data = _kept_network(kept, nodes, edges)
        if data is not None:
            write_bytes(out, data)
            try:
                os.utime(kept)   # used now: the last to be trimmed
            except OSError:
                pass
            return out
    _netconvert([netconvert, "--node-files", str(nodes), "--edge-files", str(edges), "--output-file", str(out),
                 *options], nodes, edges, out)
    if kept is not None:
        _keep_network(out, kept)
    return out


def _netconvert(cmd: list[str], nodes: Path, edges: Path, out: Path) -> None:
    """Run one netconvert command line that writes ``out``."""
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

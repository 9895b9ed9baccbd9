"""The bench's parent side: versions, processes, ratios and the report."""
from __future__ import annotations

import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORKZONE = ROOT / "scenarios" / "workzone.toml"
MARK_BEGIN, MARK_END = "<!-- bench:begin -->", "<!-- bench:end -->"
#: the bench package itself: a child process runs it with ``_child``
BENCH = Path(__file__).resolve().parent


# --- the parent: versions, processes, figures ------------------------------------------------------
class Version:
    """A version of the package: the working tree ("after") or a git revision extracted to a folder ("before")."""

    def __init__(self, name: str, path: Path, revision: str):
        self.name, self.path, self.revision = name, path, revision

    def env(self, **extra) -> dict:
        # the version's package comes first on the import path (before the installed working tree)
        return dict(os.environ, PYTHONPATH=str(self.path), **extra)


def baseline_version(revision: str, work: Path) -> Version | None:
    """The package of ``revision`` (``git archive``) in ``work``; None for ``none``."""
    if revision.lower() == "none":
        return None
    commit = subprocess.run(["git", "rev-parse", "--short", revision], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.strip()
    path = work / f"baseline-{commit}"
    path.mkdir()
    archive = subprocess.run(["git", "archive", commit], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(path)], input=archive, check=True)
    return Version("before", path, f"{revision} ({commit})")


def current_version() -> Version:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    return Version("after", ROOT, f"working tree ({commit}{', modified' if dirty else ''})")


def process(cmd: list, env=None, cwd=None) -> dict:
    """Run a command to its end: wall time, CPU time (user + system, its children included), peak RSS [MiB]."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=cwd)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        code = os.waitstatus_to_exitcode(status)
        if code not in (0, 1):
            err.seek(0)
            raise RuntimeError(f"{shlex.join(map(str, cmd))} failed ({code}):\n{err.read().decode()[-2000:]}")
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime, "rss_mib": usage.ru_maxrss / 1024, "code": code}


def child(kind: str, *args, version: Version) -> dict:
    """One measurement in a fresh process with ``version``'s package; its result and its peak RSS."""
    cmd = [sys.executable, str(BENCH), "_child", kind, *map(str, args)]
    spawned = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=version.path,
                          env=version.env(BENCH_SPAWNED=repr(spawned)))
    if proc.returncode != 0:
        raise RuntimeError(f"bench child {kind} ({version.name}) failed:\n{proc.stderr[-3000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def run_command(version: Version, scenario: Path, out: Path, *extra) -> list:
    return [sys.executable, "-m", "sumo_platoon", "run", str(scenario), "--out", str(out), "--no-progress", *extra]


def folder_mib(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 2 ** 20


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def machine() -> str:
    cpu = "unknown CPU"
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def spread(values) -> tuple[float, float, float]:
    """Median, smallest and largest of a list of figures."""
    values = [v for v in values if v == v]
    return statistics.median(values), min(values), max(values)


def ratios(a, b) -> list[float]:
    """The ratio of each repetition's pair (the kinds of one repetition ran next to each other)."""
    return [x / y for x, y in zip(a, b)]


def fmt(values, digits: int = 3, unit: str = "") -> str:
    m, lo, hi = spread(values)
    if len(values) == 1:
        return f"{m:.{digits}f}{unit}"
    return f"{m:.{digits}f}{unit} [{lo:.{digits}f}-{hi:.{digits}f}]"


#: The goals table's columns: "the floor alone" is a floor of the part on the goal's scale (see Report.goal).
GOAL_HEAD = ["goal", "target", "before", "after", "the floor alone", ""]


class Report:
    """The figures of one bench run: printed as they come, and kept for the summary, JSON and markdown."""

    def __init__(self):
        self.sections: list[tuple[str, list[str], list[list[str]], str]] = []
        self.goals: list[list[str]] = []
        self.data: dict = {}

    def table(self, title: str, head: list[str], rows: list[list[str]], note: str = "") -> None:
        self.sections.append((title, head, rows, note))
        print(f"\n{title}")
        widths = [max(len(str(r[k])) for r in [head, *rows]) for k in range(len(head))]
        for r in [head, *rows]:
            print("  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
        if note:
            print("  " + note)
        sys.stdout.flush()

    def goal(self, name: str, target: str, before: str, after: str, met: bool | None, floor: str = "-") -> None:
        """A goal's row; ``floor``: what a floor measured in the same run gives on the goal's own scale, where the
        part has one (a floor at or above the target leaves nothing for our code)."""
        self.goals.append([name, target, before, after, floor, "-" if met is None else ("met" if met else "NOT met")])

    def ratio_goal(self, name: str, limit: float, after: list, before: list | None = None,
                   floor: list | None = None) -> None:
        """A goal on a ratio: met when the median of the working tree's ratios is at most ``limit``."""
        self.goal(name, f"<= {limit:g}", fmt(before) if before else "-", fmt(after), spread(after)[0] <= limit,
                  fmt(floor) if floor else "-")

    def markdown(self, header: list[str]) -> str:
        out = header + ["", "### Goals", "", _md_table(GOAL_HEAD, self.goals)]
        for title, head, rows, note in self.sections:
            out += ["", f"### {title}", "", _md_table(head, rows)]
            if note:
                out += ["", note]
        return "\n".join(out) + "\n"


def _md_table(head, rows) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def measured(kinds: list, repeat: int, measure) -> dict:
    """``measure(kind, r)`` for every kind, repetition after repetition (interleaved); each kind's results.

    A version that lacks the part's public methods (its result says ``missing``) is left out from then on.
    """
    out: dict = {k: [] for k in kinds}
    missing: dict = {}
    for r in range(repeat):
        for k in kinds:
            if k in missing:
                continue
            res = measure(k, r)
            if "missing" in res:
                missing[k] = res["missing"]
                del out[k]
            else:
                out[k].append(res)
    out["missing"] = missing
    return out


def missing_note(res: dict, versions: list) -> str:
    """The note of a part that a version could not be measured for."""
    # a kind is a version's name, or its name and what it measures ("before changing")
    missing = {k.split()[0]: why for k, why in res["missing"].items()}
    return "".join(f"  The {k} version ({next(v.revision for v in versions if v.name == k)}) is not measured here: "
                   f"it has {why}." for k, why in missing.items())


def of(results: list, key: str) -> list:
    return [r[key] for r in results]


def version_named(versions: list, name: str):
    return next((v for v in versions if v.name == name), versions[0])



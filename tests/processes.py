"""Commands in their own processes, for the tests of signals, locks and full disks: start, watch, wait."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def start(args: list[str], env: dict | None = None, **kwargs) -> subprocess.Popen:
    """``python -m sumo_platoon ARGS`` in a new process (this checkout first on the path)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT)) | (env or {})
    return subprocess.Popen([sys.executable, "-m", "sumo_platoon", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def staging_of(out: Path) -> Path | None:
    """The staging folder a run into ``out`` works in (None: there is none)."""
    found = sorted(Path(out).parent.glob(f".{Path(out).name}.staging-*"))
    return found[0] if found else None


def running_phase(out: Path, detail: bool = False) -> str | None:
    """The phase the run into ``out`` is in, as its staging folder's summary.json says (None: not known).

    ``detail``: the phase and the step inside it, ``"insertion: SUMO inserts the platoons"``.
    """
    staging = staging_of(out)
    if staging is None:
        return None
    try:
        summary = json.loads((staging / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if summary.get("status") != "running":
        return None
    return f"{summary['phase']}: {summary.get('detail', '')}" if detail else summary.get("phase")


def pause_env(target: str, mark: Path, at: int = 1, env: dict | None = None, only: str = "") -> dict:
    """The environment of a command held at the ``at``-th call of ``target`` (``module:qualname``) in each of its
    processes (tests/pause/sitecustomize.py): it writes its pid to ``mark`` and goes on when a signal reaches it.
    With ``only``, just the processes whose command line holds that text are held."""
    paths = [str(ROOT), str(ROOT / "tests" / "pause"), (env or os.environ).get("PYTHONPATH", "")]
    return dict(env or os.environ, PYTHONPATH=os.pathsep.join(p for p in paths if p), SUMO_PLATOON_PAUSE=target,
                SUMO_PLATOON_PAUSE_MARK=str(mark), SUMO_PLATOON_PAUSE_AT=str(at), SUMO_PLATOON_PAUSE_ARGV=only)


def start_paused(args: list[str], target: str, mark: Path, at: int = 1, env: dict | None = None,
                 only: str = "") -> subprocess.Popen:
    """``python -m sumo_platoon ARGS``, held at the ``at``-th call of ``target`` (see :func:`pause_env`)."""
    return subprocess.Popen([sys.executable, "-m", "sumo_platoon", *args], cwd=ROOT,
                            env=pause_env(target, mark, at, dict(os.environ, **(env or {})), only),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_until(condition, proc, timeout: float = 60.0, what: str = "") -> None:
    """Poll ``condition()`` every 10 ms until it is true; fail if ``proc`` (a process, or a thread) ends first or
    time runs out."""
    deadline = time.monotonic() + timeout
    while not condition():
        if isinstance(proc, threading.Thread):
            if not proc.is_alive():
                raise AssertionError(f"the thread ended before {what}")
        elif proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"the command ended (exit {proc.returncode}) before {what}: {err[-2000:]}")
        if time.monotonic() > deadline:
            if not isinstance(proc, threading.Thread):
                proc.kill()
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (Linux /proc)."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(c) for c in (task / "children").read_text().split()}
            except OSError:
                continue
            todo += list(kids - out)
            out |= kids
    return out


def command_name(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def cpu_seconds(pid: int) -> float:
    """User and system CPU time [s] a process has used so far (Linux /proc; 0 when it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def alive(pid: int) -> bool:
    """Whether a process exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def summary_of(folder: Path) -> dict:
    return json.loads((Path(folder) / "summary.json").read_text())


def one_run(folder: Path) -> dict:
    """The run folder's summary, after checking it holds one run that says how it ended (nothing half done)."""
    folder = Path(folder)
    s = summary_of(folder)
    assert s["status"] in ("completed", "failed", "interrupted"), s
    if s["status"] != "completed":
        assert s["reason"] and s["cause"] and s["phase"], s
    assert not list(folder.rglob("*.part")), list(folder.rglob("*.part"))
    assert staging_of(folder) is None and not (folder.parent / f".{folder.name}.lock").exists()
    return s


def kill_tree(proc: subprocess.Popen) -> None:
    """SIGKILL a command still running and every process below it (a test that failed leaves nothing behind)."""
    if proc.poll() is not None:
        return
    for pid in descendants(proc.pid) | {proc.pid}:
        try:
            os.kill(pid, 9)
        except ProcessLookupError:
            pass
    proc.wait()

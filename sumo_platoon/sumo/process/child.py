"""One scenario run in a child process: libsumo allows one simulation per process.

Comparisons (one run per model), sweeps (one run per case, locally or on a
Dask worker) and the equilibrium measurement all run scenarios this way.
:func:`run_child` writes a spec file, starts ``python -m
sumo_platoon.sumo.run.child_entry SPEC`` and waits; the child runs the scenario
into the spec's run folder and writes ``result.json`` beside the spec.

A spec is a dict with:

- ``scenario``: a scenario file, with ``overrides`` (dotted keys) applied, or
  ``scenario_data``: a scenario as a dict (checked like a file), with ``source``
  naming it in messages;
- ``out_dir``: the run folder;
- ``hooks``: names of :data:`sumo_platoon.sumo.run.hooks.HOOKS` (omitted: the default hooks).

The result is ``{"status": ..., "reason": ..., "exit": ..., "error": ...}``:
the run's status (``completed``, ``failed``, ``interrupted``) and reason;
reason ``scenario_error`` for a mistake in the scenario (exit 2), ``error``
when the run raised, ``crashed`` when the process died without a result.

Each child runs in its own process group and is ended with the command:
:class:`ChildProcesses` sends SIGTERM to the children still running when the
command stops, and kills the group of any that does not end within
:data:`GRACE_S` seconds.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from ...io.files import signals_deferred, write_json
from ...io.interrupts import SignalNote

#: [s] how long an ended command waits for a child to write its interrupted run before killing it.
GRACE_S = 15.0


class ChildProcesses:
    """The child processes a command started, so that they all end with it (thread-safe)."""

    def __init__(self):
        self._running: set[subprocess.Popen] = set()
        self._lock = threading.Lock()
        self.stopping = False

    def start(self, cmd: list[str], die_with_parent: bool = False, **kwargs) -> subprocess.Popen:
        """Start ``cmd`` in its own process group; ``die_with_parent``: the kernel kills it (SIGKILL) when the
        thread that started it ends, as when a Dask worker dies mid-case (Linux; elsewhere ignored)."""
        if die_with_parent and _PRCTL is not None:
            kwargs["preexec_fn"] = _die_with_parent
        # a signal inside Popen itself would leave the child unknown here, running on its own
        with self._lock, signals_deferred():
            if self.stopping:
                raise InterruptedError("the command is stopping: no new child process")
            proc = subprocess.Popen(cmd, process_group=0, **kwargs)
            self._running.add(proc)
        return proc

    def done(self, proc: subprocess.Popen) -> None:
        with self._lock:
            self._running.discard(proc)

    def stop(self, proc: subprocess.Popen, sig: int = signal.SIGTERM, grace: float = GRACE_S) -> None:
        """End one child whose output nobody reads any more: ``sig`` (the command's own signal), its pipes
        drained while it writes its run as interrupted, SIGKILL to its group after ``grace`` seconds."""
        _signal_group(proc, sig, group=False)
        try:
            proc.communicate(timeout=grace)
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL, group=True)
            proc.communicate()

    def terminate(self, grace: float = GRACE_S) -> None:
        """SIGTERM to every child still running; after ``grace`` seconds SIGKILL to the groups of those left."""
        with self._lock:
            self.stopping = True
            procs = list(self._running)
        for proc in procs:
            _signal_group(proc, signal.SIGTERM, group=False)
        deadline = time.monotonic() + grace
        for proc in procs:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
            _signal_group(proc, signal.SIGKILL, group=True)   # whatever is left of its group (a forked run, SUMO)
            proc.wait()


def _libc_prctl():
    """libc's prctl, loaded once here: the child between fork and exec only calls it (Linux; None elsewhere)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _libc_prctl()
#: Linux's PR_SET_PDEATHSIG: the signal a process gets when its parent (the thread that forked it) ends.
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    _PRCTL(_PR_SET_PDEATHSIG, int(signal.SIGKILL))


def _signal_group(proc: subprocess.Popen, sig: int, group: bool) -> None:
    try:
        if group:
            os.killpg(proc.pid, sig)
        elif proc.poll() is None:
            os.kill(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass

#: The module the child process runs.
ENTRY = "sumo_platoon.sumo.run.child_entry"


def _package_root() -> str:
    return str(Path(__file__).resolve().parents[3])   # the folder sumo_platoon is in


def result_path_of(spec_path: Path) -> Path:
    """Where the child writes the result of a spec: ``result.json`` beside ``spec.json``,
    ``NAME.result.json`` beside any other ``NAME.json``."""
    spec_path = Path(spec_path)
    return spec_path.with_name("result.json" if spec_path.name == "spec.json" else f"{spec_path.stem}.result.json")


def run_child(spec: dict, spec_path: Path, children: ChildProcesses | None = None) -> dict:
    """Run ``spec`` in a fresh Python process and return its result (never raises for a failed run).

    The result file is :func:`result_path_of` the spec.  ``children`` keeps
    the process, so that the command can end it; without one, the process is
    ended here if waiting for it is interrupted.
    """
    spec_path = Path(spec_path)
    spec_path.parent.mkdir(parents=True, exist_ok=True)
    result_path = result_path_of(spec_path)
    if result_path.exists():
        result_path.unlink()
    write_json(spec_path, spec)
    env = dict(os.environ)
    # the child finds this package even where it is not installed (a Dask worker on a shared folder)
    env["PYTHONPATH"] = os.pathsep.join([_package_root()] + [p for p in [env.get("PYTHONPATH")] if p])
    group = children if children is not None else ChildProcesses()
    proc = None
    try:
        proc = group.start([sys.executable, "-m", ENTRY, str(spec_path)], die_with_parent=True, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        stdout, stderr = proc.communicate()
    except BaseException as exc:
        with SignalNote():   # a second Ctrl-C must not cut this short: the child is ended before it leaves the set
            if proc is not None:   # it writes its run folder as interrupted, by the signal the command got
                group.stop(proc, getattr(exc, "signum", signal.SIGINT if isinstance(exc, KeyboardInterrupt)
                                         else signal.SIGTERM))
            if children is None:
                group.terminate()   # every child of the group (also when Popen was cut short)
        raise
    finally:
        if proc is not None:
            group.done(proc)
    return read_result(result_path, proc.returncode, stderr or stdout)


def read_result(result_path: Path, returncode: int, output: str) -> dict:
    """A child's result file, or a result saying how the process ended without one."""
    try:
        return json.loads(result_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        tail = (output or "").strip().splitlines()
        how = f"was killed by {signal.Signals(-returncode).name}" if returncode < 0 \
            else f"exited with status {returncode}"
        stopped = -returncode in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)   # ended with the command
        return {"status": "interrupted" if stopped else "failed",
                "reason": signal.Signals(-returncode).name.lower() if stopped else "crashed", "exit": returncode,
                "error": f"the run's process {how} before it wrote a result: {tail[-1] if tail else 'no output'}"}

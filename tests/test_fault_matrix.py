"""The fault matrix: every command against every state a folder can be in, and against SIGINT and SIGTERM in
every phase.

Each cell checks what a user sees: the exit status the table gives, one ``error:`` line naming the
problem (exit 2), no traceback, no part file, no staging folder or lock left, no child process left,
and a folder refused with exit 2 left exactly as it was.

The table has one row per command (:data:`COMMANDS`): how to build its command line for a folder,
what it gives for each state, and where its work is (for the signals).  A new command is one row;
``test_every_command_has_a_row`` fails until it has one.  The folders are copies of one real run, one
real compare folder and one real sweep folder, made once per session.
"""
from __future__ import annotations

import functools
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

from capacity_study import write_study
from conftest import SHORT
from processes import ROOT, alive, descendants, kill_tree, pause_env
from sumo_platoon.cli import build_parser, main
from sumo_platoon.io.transaction import FolderLock
from sumo_platoon.scenario.battery import road_files
from sumo_platoon.scenario.writer import scenario_toml
from sumo_platoon.sumo.prepare.network import build_network

#: The states a folder can be in, each built from the session's real folders by :func:`make_state`.
STATES = ("completed", "missing", "file", "empty", "running", "killed", "interrupted", "failed", "crashed",
          "truncated", "corrupted", "read-only", "older", "compare", "sweep", "init")
#: States that hold a run folder (whatever became of its run).
RUN_STATES = ("completed", "running", "killed", "interrupted", "failed", "crashed", "truncated", "corrupted",
              "read-only", "older")
#: Where a signal lands: before the command does anything, inside its work, inside a write (a part file exists).
PHASES = {"start": "sumo_platoon.cli:_dispatch", "work": None, "write": "sumo_platoon.io.files:fsync_file"}
#: A short run: 3 vehicles, 30 s (300 steps: a signal lands in its loop).
SMALL = ["--end", "30", "--set", "platoon.vehicles=3"]
OK = (0, None)


@dataclass(frozen=True)
class Command:
    """One row: ``argv(folder, sources)``, the outcome ``(exit, words of the error line)`` for each state
    (``default`` for the others), the function its work is in, the state its signal cells start from,
    the states whose cells are slow (a real run, or figures drawn) and the phases it has."""

    name: str
    argv: Callable
    outcomes: dict
    work: str
    default: tuple | None = None
    signal_state: str = "completed"
    slow: tuple = ()
    phases: tuple = tuple(PHASES)   # a command that writes no file has no write phase

    def outcome(self, state: str) -> tuple:
        return self.outcomes.get(state, self.default)


def _reading(what: str, **special) -> dict:
    """The outcomes of a command that reads a run folder (``what``: how its error lines name one)."""
    return {"missing": (2, "no such folder"), "file": (2, f"is a file, not a {what}"),
            "empty": (2, "is an empty folder"), "running": (2, "a run (pid"), "killed": (2, 'says "running"'),
            "older": (2, "is from an older version"), "compare": (2, "is a compare folder"),
            "sweep": (2, "is a sweep folder"), "init": (2, "holds a scenario (scenario.toml) but no run"),
            "completed": OK, "interrupted": OK, "failed": OK, "crashed": OK, "truncated": OK, "corrupted": OK,
            "read-only": (2, "is read-only"), **special}


SHA = (2, "its bytes differ from the SHA-256 that summary.json records")
DIFFER = (1, None)   # diff: the two folders differ
REPORTING = {"truncated": SHA, "corrupted": SHA, "compare": OK}

COMMANDS = (
    Command("run", lambda f, s: ["run", str(SHORT), "--out", str(f), "--no-progress", *SMALL],
            {"missing": OK, "empty": OK, "file": (2, "exists and is a file, not a folder"),
             **{k: (2, "exists and is not a run folder") for k in ("compare", "sweep", "init")}},
            "sumo_platoon.sumo.run.loop:Loop.step", default=(2, "holds a run folder already"), signal_state="missing",
            slow=("missing", "empty")),
    Command("compare", lambda f, s: ["compare", str(SHORT), "--out", str(f), "--models", "paper", "--no-progress",
                                     *SMALL],
            {"missing": OK, "empty": OK, "file": (2, "exists and is a file, not a folder"),
             "compare": (2, "holds a comparison folder already")},
            "sumo_platoon.sumo.run.loop:Loop.step", default=(2, "exists and is not a comparison folder"),
            signal_state="missing", slow=("missing", "empty")),
    Command("sweep", lambda f, s: ["sweep", str(s["sweep_file"]), "--out", str(f), "--workers", "1", "--no-progress"],
            {"missing": OK, "empty": OK, "sweep": OK, "file": (2, "exists and is a file, not a folder")},
            "sumo_platoon.sumo.run.loop:Loop.step", default=(2, "exists and is not a sweep folder"),
            signal_state="missing", slow=("missing", "empty", "sweep")),
    Command("validate", lambda f, s: ["validate", str(f)], _reading("run folder"), "sumo_platoon.sumo.readouts.detectors:validate_run"),
    Command("check", lambda f, s: ["check", str(SHORT), "--run", str(f)],
            _reading("run folder", crashed=(2, "the run ended (crashed) before it had any"), **{"read-only": OK}),
            "sumo_platoon.control.theorem:assess"),
    Command("report", lambda f, s: ["report", str(f)], _reading("run or compare folder", **REPORTING),
            "sumo_platoon.report.page:write_report", signal_state="crashed",
            slow=("completed", "interrupted", "failed", "crashed", "compare")),
    Command("plot", lambda f, s: ["plot", str(f)], _reading("run or compare folder", **REPORTING),
            "sumo_platoon.report.plot:write_figures", signal_state="crashed",
            slow=("completed", "interrupted", "failed", "crashed", "compare")),
    Command("export", lambda f, s: ["export", str(f), "--csv"],
            _reading("run folder", truncated=SHA, corrupted=SHA, crashed=(2, "has no trajectories.parquet")),
            "sumo_platoon.io.trajectories:export_csv"),
    Command("diff", lambda f, s: ["diff", str(f), str(s["run"])],
            _reading("run folder", empty=(2, "not a run folder (no summary.json), while"),
                     compare=(2, "not a run folder (no summary.json), while"),
                     sweep=(2, "not a run folder (no summary.json), while"),
                     init=(2, "not a run folder (no summary.json), while"),
                     interrupted=DIFFER, failed=DIFFER, crashed=DIFFER, truncated=SHA, corrupted=SHA,
                     **{"read-only": OK}),
            "sumo_platoon.analysis.run_diff:run_difference", phases=("start", "work")),
    *(Command(name, lambda f, s, name=name: [name, str(s["study_file"]), "--out", str(f), "--workers", "1",
                                             "--no-progress"],
              {"missing": OK, "empty": OK, "file": (2, "exists and is a file, not a folder")},
              "sumo_platoon.experiments.capacity:run_command", default=(2, "exists and is not a capacity study folder"),
              signal_state="missing", slow=("missing", "empty")) for name in ("capacity", "calibrate")),
    Command("battery", lambda f, s: ["battery", str(SHORT), "--cases", "r157_cut_in_30m", "--out", str(f), "--workers",
                                     "1", "--no-progress"],
            {"missing": OK, "empty": OK, "file": (2, "exists and is a file, not a folder")},
            "sumo_platoon.sumo.run.loop:Loop.step", default=(2, "exists and is not a battery folder"),
            signal_state="missing", slow=("missing", "empty")),
    Command("falsify", lambda f, s: ["falsify", str(s["falsify_file"]), "--budget", "2", "--out", str(f), "--workers",
                                     "1", "--no-progress"],
            {"missing": OK, "empty": OK, "file": (2, "exists and is a file, not a folder")},
            "sumo_platoon.sumo.run.loop:Loop.step", default=(2, "exists and is not a falsification folder"),
            signal_state="missing", slow=("missing", "empty")),
    Command("init", lambda f, s: ["init", str(f)],
            {"missing": OK, "empty": OK, "file": (2, "is a file, not a folder"),
             "compare": (2, "holds a compare folder"), "sweep": (2, "holds a sweep folder"),
             "init": (2, "already there; --force overwrites")},
            "sumo_platoon.scenario.starter:starter_files", default=(2, "holds a run folder"), signal_state="missing"),
)
BY_NAME = {c.name: c for c in COMMANDS}


# --- the folders ----------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def sources(tmp_path_factory):
    """One real run folder, compare folder, sweep folder and init folder of the short scenario (3 vehicles)."""
    base = tmp_path_factory.mktemp("sources")
    sweep_file = base / "sweep.toml"
    sweep_file.write_text(f'scenario = "{SHORT}"\n[set]\nsimulation.end = 30.0\nplatoon.vehicles = 3\n'
                          "[[cases]]\ncontroller.speed_gain = 1.5\n")
    quiet = ["--no-progress"]
    assert main(["run", str(SHORT), "--out", str(base / "run"), *quiet, "--end", "10",
                 "--set", "platoon.vehicles=3"]) == 0
    assert main(["compare", str(SHORT), "--out", str(base / "compare"), "--models", "paper", *quiet, *SMALL]) == 0
    assert main(["sweep", str(sweep_file), "--out", str(base / "sweep"), "--workers", "1", *quiet]) == 0
    assert main(["init", str(base / "init")]) == 0
    return {"run": base / "run", "compare": base / "compare", "sweep": base / "sweep", "init": base / "init",
            "sweep_file": sweep_file, "study_file": tiny_study(base / "study"),
            "falsify_file": tiny_falsification(base / "falsify")}


def tiny_study(folder: Path) -> Path:
    """A capacity study of two short cases of human drivers (3 minutes, a queue), with a calibration grid of one
    point: capacity and calibrate run it in seconds."""
    return write_study(folder, controllers='["human"]', shares="[0.0]", extra=TINY_CALIBRATION,
                       times="[0.0, 20.0, 180.0]", flows="[2400.0, 3600.0, 3600.0]")


def tiny_falsification(folder: Path) -> Path:
    """A falsification study of the leader's braking on the battery's straight road: 3 vehicles, 5 s (a trial
    runs in about a second)."""
    folder.mkdir()
    for name, text in road_files(20.0).items():
        (folder / name).write_text(text)
    build_network(folder / "road.nod.xml", folder / "road_20_00.edg.xml", folder / "road.net.xml")
    base = {"simulation": {"end": 5.0}, "network": {"net": "road.net.xml"}, "route": {"edges": ["road"]},
            "platoon": {"vehicles": 3, "time_headway": 1.0, "speed": 20.0, "leader_position": 300.0},
            "detectors": {"enabled": False}, "script": {"segments": [{"at": 1.0, "accel": -1.0}]}}
    (folder / "base.toml").write_text(scenario_toml(base))
    path = folder / "study.toml"
    path.write_text('[falsify]\nscenario = "base.toml"\nseed = 4\nsamplers = ["random"]\n\n'
                    '[space]\n"script.segments[0].accel" = [-3.0, 0.0]\n')
    return path


TINY_CALIBRATION = "\n[calibrate]\nseeds = 2\nband = [0.0, 100000.0]\n\n[calibrate.grid]\ntau = [1.0]\n"


def _edit_summary(folder: Path, change: dict, drop=()) -> None:
    path = folder / "summary.json"
    summary = json.loads(path.read_text()) | change
    for key in drop:
        summary.pop(key, None)
    path.write_text(json.dumps(summary))


def _drop_trajectories(folder: Path) -> None:
    for path in folder.glob("trajectories.*"):
        path.unlink()


def _flip_bytes(path: Path, where: float, count: int = 8) -> None:
    data = bytearray(path.read_bytes())
    start = int(len(data) * where)
    for k in range(start, start + count):
        data[k] ^= 0x55
    path.write_bytes(bytes(data))


def _read_only(folder: Path):
    """Make a folder that no process may write into (root included); what undoes it.  Skips where neither
    ``chattr +i`` nor the permissions can."""
    if os.geteuid() != 0:
        folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
        return lambda: folder.chmod(stat.S_IRWXU)
    done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True) if shutil.which("chattr") else None
    if done is None or done.returncode != 0:
        pytest.skip("cannot make a folder read-only for root here (no chattr +i)")
    return lambda: subprocess.run(["chattr", "-i", str(folder)], check=True)


def make_state(state: str, sources: dict, where: Path):
    """The folder of ``state`` under ``where``, and what undoes its setup (None: nothing to undo)."""
    folder = where / "folder"
    if state == "missing":
        return folder, None
    if state == "file":
        folder.write_text("not a folder\n")
        return folder, None
    if state == "empty":
        folder.mkdir()
        return folder, None
    source = {"compare": "compare", "sweep": "sweep", "init": "init"}.get(state, "run")
    shutil.copytree(sources[source], folder)
    undo = None
    if state == "running":   # a run is writing it: it holds the folder's lock
        lock = FolderLock(folder)
        lock.acquire()
        undo = lock.release
    elif state == "killed":   # what a hard kill leaves: the summary of a run still going, no trajectories
        _drop_trajectories(folder)
        (folder / "summary.json").write_text(json.dumps({"status": "running", "phase": "loop", "detail": "",
                                                         "vehicles": 3, "time_reached": 0.0}))
    elif state == "interrupted":
        _edit_summary(folder, {"status": "interrupted", "reason": "sigint", "phase": "loop",
                               "cause": "interrupted by the user (Ctrl-C) at t = 4.00 s, during the loop"})
    elif state == "failed":
        _edit_summary(folder, {"status": "failed", "reason": "sumo_error", "phase": "loop",
                               "cause": "SUMO error at t = 4.00 s: vehicle 'platoon.2' is not known"})
    elif state == "crashed":   # what the command writes when the run's process died: no figures, no trajectories
        _drop_trajectories(folder)
        (folder / "vehicles.csv").unlink()
        (folder / "summary.json").write_text(json.dumps({
            "status": "failed", "cause": "the run's process was killed by SIGSEGV during the loop",
            "reason": "crashed", "phase": "loop", "vehicles": 3, "steps": None, "time_reached": 4.0}))
    elif state == "truncated":
        path = folder / "trajectories.parquet"
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif state == "corrupted":   # bytes changed inside the file, its length the same
        _flip_bytes(folder / "trajectories.parquet", 0.4)
    elif state == "read-only":
        undo = _read_only(folder)
    elif state == "older":   # sumo-platoon 0.2.0 said "collision" as the status
        _edit_summary(folder, {"status": "collision"}, drop=("reason", "phase"))
    return folder, undo


# --- what every cell checks -------------------------------------------------------------------------------
def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its size and modification time (a folder that must not change)."""
    if not folder.exists():
        return {}
    if folder.is_file():
        return {folder.name: (folder.stat().st_size, folder.stat().st_mtime_ns)}
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")
            if p.is_file()}


def leftovers(where: Path, allowed=()) -> list[str]:
    """Part files, staging folders and locks under ``where`` (but ``allowed``)."""
    found = [p for p in where.rglob("*") if p.name.endswith(".part") or ".staging-" in p.name
             or (p.name.startswith(".") and p.name.endswith(".lock"))]
    return sorted(str(p) for p in found if p not in allowed)


def check_lines(err: str, code: int, words: str | None) -> None:
    """No traceback; every line of stderr is one of the command's own; exit 2 is exactly one error line."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    own = ("error: ", "sumo-platoon: error: ", "note: ", "warning: ", "interrupted by the user (Ctrl-C)",
           "terminated (SIGTERM)")
    assert all(ln.startswith(own) for ln in lines), lines
    errors = [ln for ln in lines if "error: " in ln]
    if code == 2:
        assert len(errors) == 1 and words in errors[0], lines
    else:
        assert not errors, lines


def cells():
    for command in COMMANDS:
        for state in STATES:
            marks = [pytest.mark.slow] if state in command.slow else []
            yield pytest.param(command.name, state, marks=marks, id=f"{command.name}-{state}")


#: The user a read-only cell runs its command as when the tests run as root (root may write anywhere).
NOBODY = 65534


@functools.lru_cache(maxsize=1)
def _can_run_as_nobody() -> bool:
    """Root, with setpriv, and this checkout's Python and package readable by ``NOBODY``."""
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        return False
    done = subprocess.run(_as_nobody([sys.executable, "-c", "import sumo_platoon"]), capture_output=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd="/")
    return done.returncode == 0


def _as_nobody(cmd: list[str]) -> list[str]:
    return ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups", *cmd]


#: Runs each command of a JSON {name: argv} as the user it is started as; prints {name: exit, stdout, stderr}.
AS_NOBODY = """
import contextlib, io, json, sys
from sumo_platoon.cli import main
results = {}
for name, argv in json.loads(sys.argv[1]).items():
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    results[name] = {"code": code, "stdout": out.getvalue()[-1500:], "stderr": err.getvalue()}
print(json.dumps(results))
"""


@pytest.fixture(scope="module")
def read_only_as_nobody(sources):
    """Every command's read-only cell run as a user without root (None: the tests do not run as root, or that
    user cannot run this checkout): the session's folders copied where that user can read them, the run folder
    made read-only (0555, its files root's own), all the commands in one process started by setpriv."""
    if not _can_run_as_nobody():
        yield None
        return
    place = Path(tempfile.mkdtemp(prefix="sumo-platoon-read-only-"))
    try:
        place.chmod(0o755)
        base = Path(sources["run"]).parent
        shutil.copytree(base, place / "sources")
        mine = {k: place / "sources" / Path(v).relative_to(base) for k, v in sources.items()}
        folder = place / "folder"
        shutil.copytree(mine["run"], folder)
        home = place / "home"
        home.mkdir()
        os.chown(home, NOBODY, NOBODY)
        subprocess.run(["chmod", "-R", "a+rX", str(place)], check=True)
        folder.chmod(0o555)
        before = snapshot(folder)
        argv = {c.name: c.argv(folder, mine) for c in COMMANDS}
        env = dict(os.environ, PYTHONPATH=str(ROOT), HOME=str(home), MPLCONFIGDIR=str(home))
        done = subprocess.run(_as_nobody([sys.executable, "-c", AS_NOBODY, json.dumps(argv)]), cwd=home, env=env,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-3000:]
        results = json.loads(done.stdout.strip().splitlines()[-1])
        yield {"results": results, "unchanged": snapshot(folder) == before, "leftovers": leftovers(place)}
    finally:
        subprocess.run(["chmod", "-R", "u+w", str(place)], check=False)
        shutil.rmtree(place, ignore_errors=True)


@pytest.mark.parametrize("name, state", list(cells()))
def test_state(name, state, sources, tmp_path, capsys, request):
    command = BY_NAME[name]
    expected_code, words = command.outcome(state)
    if state == "read-only" and request.getfixturevalue("read_only_as_nobody") is not None:
        ran = request.getfixturevalue("read_only_as_nobody")
        mine = ran["results"][name]
        assert mine["code"] == expected_code, f"{name} on read-only as uid {NOBODY}: exit {mine['code']}\n" \
            f"{mine['stdout']}\n{mine['stderr'][-1500:]}"
        check_lines(mine["stderr"], mine["code"], words)
        assert ran["unchanged"] and not ran["leftovers"]   # nothing written into the folder, nothing left beside
        return
    folder, undo = make_state(state, sources, tmp_path)
    before, kids = snapshot(folder), descendants(os.getpid())
    lock = folder.parent / f".{folder.name}.lock"
    try:
        capsys.readouterr()
        code = main(command.argv(folder, sources))
        out, err = capsys.readouterr()
        left = leftovers(tmp_path, allowed=[lock] if state == "running" else [])
    finally:
        if undo is not None:
            undo()
    assert code == expected_code, f"{name} on {state}: exit {code}\n{out[-1500:]}\n{err[-1500:]}"
    check_lines(err, code, words)
    assert not left, left
    assert not [p for p in descendants(os.getpid()) - kids if alive(p)]
    if code == 2:   # refused: nothing written, nothing lost
        assert snapshot(folder) == before
    if code == 0 and name in ("run", "compare"):
        summaries = list(folder.rglob("summary.json"))
        assert summaries and all(json.loads(p.read_text())["status"] == "completed" for p in summaries)


def test_every_command_has_a_row():
    """A command the parser has and the matrix has not fails here: add its row to COMMANDS."""
    sub = next(a for a in build_parser()._actions if isinstance(a, type(build_parser()._subparsers._group_actions[0])))
    assert set(sub.choices) == set(BY_NAME)
    assert all(c.outcome(s) is not None for c in COMMANDS for s in STATES)
    assert len(list(cells())) == len(COMMANDS) * len(STATES)


# --- signals in every phase --------------------------------------------------------------------------------
def signal_cells():
    for command in COMMANDS:
        for sig in (signal.SIGINT, signal.SIGTERM):
            for phase in command.phases:
                yield pytest.param(command.name, sig, phase, id=f"{command.name}-{sig.name}-{phase}")


@pytest.mark.slow
@pytest.mark.parametrize("name, sig, phase", list(signal_cells()))
def test_signal(name, sig, phase, sources, tmp_path):
    command = BY_NAME[name]
    folder, undo = make_state(command.signal_state, sources, tmp_path)
    mark = tmp_path / "paused"
    proc = subprocess.Popen([sys.executable, "-m", "sumo_platoon", *command.argv(folder, sources)], cwd=tmp_path,
                            env=pause_env(PHASES[phase] or command.work, mark), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not mark.exists():
            assert proc.poll() is None, f"{name} ended before its {phase} phase: {proc.communicate()}"
            assert time.monotonic() < deadline, f"{name} never reached its {phase} phase"
            time.sleep(0.01)
        kids = descendants(proc.pid)
        # the paused process (the command itself, or a run's or a model's process the command passes the signal
        # on to) goes on as soon as the signal reaches it (tests/pause/sitecustomize.py)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=120)
    finally:
        kill_tree(proc)   # a cell that failed leaves nothing running
        if undo is not None:
            undo()
    assert proc.returncode == 1, f"{name} {sig.name} in {phase}: exit {proc.returncode}\n{out[-1500:]}\n{err[-1500:]}"
    check_lines(err, 1, None)
    assert not leftovers(tmp_path)
    assert not [k for k in kids if alive(k)]
    for path in folder.rglob("summary.json") if folder.is_dir() and name in ("run", "compare", "sweep") else ():
        assert json.loads(path.read_text())["status"] == "interrupted", path

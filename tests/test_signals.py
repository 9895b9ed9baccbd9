"""Signals in every phase of a run (netconvert, SUMO's insertion, the loop, the outputs), with real SUMO.

Each test starts ``sumo-platoon run`` in its own process, waits for the phase
(the staging folder's summary.json says it, or the netconvert process shows),
sends the signal and checks: exit status 1, no traceback, no process of the
run left, and a run folder holding one run whose status says interrupted and
in which phase.
"""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pandas as pd
import pytest

from conftest import dump_toml, scenario_dict
from processes import (ROOT, alive, command_name, cpu_seconds, descendants, one_run, running_phase, start,
                       start_paused, wait_until)
from sumo_platoon.io.trajectories import read_trajectories

pytestmark = pytest.mark.slow
WORKZONE = ROOT / "scenarios" / "workzone.toml"


def finish(proc, timeout: float = 60.0):
    out, err = proc.communicate(timeout=timeout)
    assert "Traceback" not in err, err
    return out, err


#: netconvert runs, whatever a network cache holds.
NETCONVERT_RUNS = {"SUMO_PLATOON_CACHE": "off"}


def big_grid(folder: Path, n: int = 100) -> dict:
    """The short road beside an n x n grid: netconvert takes a second or more."""
    nodes = ['<node id="a" x="0" y="0"/>', '<node id="b" x="1500" y="0"/>', '<node id="c" x="3000" y="0"/>',
             '<node id="d" x="3500" y="0"/>']
    edges = ['<edge id="up" from="a" to="b" numLanes="1" speed="20"/>',
             '<edge id="zone" from="b" to="c" numLanes="1" speed="10"/>',
             '<edge id="down" from="c" to="d" numLanes="1" speed="20"/>']
    for i in range(n):
        for j in range(n):
            nodes.append(f'<node id="g{i}_{j}" x="{i * 100}" y="{10000 + j * 100}"/>')
            if i:
                edges.append(f'<edge id="h{i}_{j}" from="g{i - 1}_{j}" to="g{i}_{j}" speed="13"/>')
            if j:
                edges.append(f'<edge id="v{i}_{j}" from="g{i}_{j - 1}" to="g{i}_{j}" speed="13"/>')
    (folder / "grid.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    (folder / "grid.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    data = scenario_dict()
    data["network"] = {"nodes": str(folder / "grid.nod.xml"), "edges": str(folder / "grid.edg.xml")}
    return data


def long_road(folder: Path, vehicles: int) -> Path:
    """A straight 2500 km road and a platoon of ``vehicles`` on it (SUMO inserts them all in one step)."""
    (folder / "long.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="2500000" y="0"/>'
                                         '<node id="c" x="2510000" y="0"/></nodes>')
    (folder / "long.edg.xml").write_text('<edges><edge id="up" from="a" to="b" numLanes="1" speed="20"/>'
                                         '<edge id="down" from="b" to="c" numLanes="1" speed="20"/></edges>')
    data = {"simulation": {"end": 20.0}, "network": {"nodes": str(folder / "long.nod.xml"),
                                                     "edges": str(folder / "long.edg.xml")},
            "route": {"edges": ["up", "down"]},
            "platoon": {"vehicles": vehicles, "time_headway": 1.0, "leader_position": 2_450_000.0},
            "detectors": {"enabled": False}, "output": {"parquet": False}}
    path = folder / "long.toml"
    path.write_text(dump_toml(data))
    return path


def test_sigterm_during_netconvert_ends_netconvert_with_the_command(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(dump_toml(big_grid(tmp_path)))
    out = tmp_path / "run"
    proc = start(["run", str(path), "--out", str(out), "--no-progress"], env=NETCONVERT_RUNS)
    netconvert = []

    def netconvert_runs():
        netconvert[:] = [p for p in descendants(proc.pid) if command_name(p) == "netconvert"]
        return bool(netconvert)

    wait_until(netconvert_runs, proc, what="netconvert")
    proc.send_signal(signal.SIGTERM)
    finish(proc)
    assert proc.returncode == 1
    assert not alive(netconvert[0])
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigterm", "prepare")
    assert "netconvert" in s["cause"] and "terminated (SIGTERM)" in s["cause"]
    assert not (out / "network.net.xml").exists()   # netconvert's half-written network is not kept
    assert (out / "scenario.json").is_file()


def test_ctrl_c_during_netconvert_leaves_a_summary(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(dump_toml(big_grid(tmp_path)))
    out = tmp_path / "run"
    proc = start(["run", str(path), "--out", str(out), "--no-progress"], env=NETCONVERT_RUNS)
    wait_until(lambda: any(command_name(p) == "netconvert" for p in descendants(proc.pid)), proc, what="netconvert")
    proc.send_signal(signal.SIGINT)
    finish(proc)
    assert proc.returncode == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigint", "prepare")


def test_sigterm_during_sumos_insertion_ends_the_run_there_within_the_grace(tmp_path):
    from sumo_platoon.sumo.process.isolate import INSERTION_GRACE_S

    out = tmp_path / "run"
    proc = start(["run", str(long_road(tmp_path, 5000)), "--out", str(out), "--no-progress"])
    wait_until(lambda: running_phase(out) == "insertion", proc, what="the insertion")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    finish(proc)
    # answered when SUMO returns within the grace, else killed at its end: either way at once
    assert time.monotonic() - t0 < INSERTION_GRACE_S + 5
    assert proc.returncode == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigterm", "insertion")
    assert s["vehicles"] == 5000 and not s.get("steps")


def test_a_signal_while_sumo_starts_ends_the_run_before_its_first_step(tmp_path):
    """SUMO's first step inserts the whole platoon (seconds for thousands of vehicles): a signal that reached the
    run while SUMO was loading stops the run before that step, not after it."""
    out, mark = tmp_path / "run", tmp_path / "paused"
    proc = start_paused(["run", str(long_road(tmp_path, 5000)), "--out", str(out), "--no-progress"],
                        "sumo_platoon.sumo.kernel:SumoKernel.start", mark)
    wait_until(mark.exists, proc, timeout=120, what="SUMO's start")
    proc.send_signal(signal.SIGTERM)   # the run's process goes on into SUMO's start once it has the signal
    finish(proc)
    assert proc.returncode == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigterm", "insertion")
    assert "at t = 0.00 s" in s["cause"] and not s.get("steps")
    assert "Simulation ended at time: 0.00" in (out / "sumo.log").read_text()


def test_sigterm_while_sumo_inserts_for_long_kills_it_after_the_insertion_grace(tmp_path):
    from sumo_platoon.sumo.process.isolate import INSERTION_GRACE_S

    out = tmp_path / "run"
    proc = start(["run", str(long_road(tmp_path, 30000)), "--out", str(out), "--no-progress"])
    wait_until(lambda: running_phase(out, detail=True) == "insertion: SUMO inserts the platoons", proc,
               timeout=120, what="SUMO's first step")
    kids = descendants(proc.pid)
    (child,) = [k for k in kids if command_name(k) == command_name(proc.pid)]   # the run's process (a fork)
    # inside SUMO's first step (inserting 30000 vehicles takes tens of seconds) once the run's process has spent
    # CPU time since it said so: the Python between saying it and calling SUMO takes microseconds
    busy = cpu_seconds(child) + 0.3
    wait_until(lambda: cpu_seconds(child) >= busy, proc, timeout=120, what="0.3 s of CPU inside SUMO's first step")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    finish(proc)
    took = time.monotonic() - t0
    assert proc.returncode == 1
    assert INSERTION_GRACE_S <= took < INSERTION_GRACE_S + 2   # SIGTERM takes effect within a second or so
    assert not any(alive(k) for k in kids)
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigterm", "insertion")
    assert f"did not answer within {INSERTION_GRACE_S:g} s (inside SUMO) and was killed" in s["cause"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_loop_leaves_a_readable_folder(tmp_path, sig):
    out, mark = tmp_path / "run", tmp_path / "paused"
    # held at its 200th step (t = 20 s of 450 s), whatever the machine's speed
    proc = start_paused(["run", str(WORKZONE), "--out", str(out), "--no-progress"],
                        "sumo_platoon.sumo.run.loop:Loop.advance", mark, at=200)
    wait_until(mark.exists, proc, what="the loop's 200th step")
    proc.send_signal(sig)
    stdout, _ = finish(proc)
    assert proc.returncode == 1 and "interrupted" in stdout
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", signal.Signals(sig).name.lower(), "loop")
    # the signal lands in the same place on any machine: SUMO at t = 20.1 s (its insertion step first)
    assert (s["steps"], s["time_reached"]) == (200, pytest.approx(20.1))
    traj = read_trajectories(out)
    # the signal may land between logging a step and SUMO taking it
    assert len(traj) == s["trajectory_rows"] in (100 * s["steps"], 100 * (s["steps"] + 1))
    assert (traj.groupby("time").size() == 100).all()
    assert len(pd.read_csv(out / "vehicles.csv")) == 100


def test_sigterm_in_the_loop_ends_a_traci_sumo_with_the_command(tmp_path):
    out = tmp_path / "run"
    proc = start(["run", str(WORKZONE), "--out", str(out), "--no-progress", "--backend", "traci"])
    wait_until(lambda: running_phase(out) == "loop", proc, what="the loop")
    sumo = [p for p in descendants(proc.pid) if command_name(p) == "sumo"]
    assert sumo
    proc.send_signal(signal.SIGTERM)
    finish(proc)
    assert proc.returncode == 1
    assert not any(alive(p) for p in sumo)
    assert one_run(out)["status"] == "interrupted"


def test_a_burst_of_ctrl_c_while_the_outputs_are_written(tmp_path):
    out, mark = tmp_path / "run", tmp_path / "paused"
    proc = start_paused(["run", str(WORKZONE), "--out", str(out), "--no-progress"],
                        "sumo_platoon.sumo.run.supervision:Run.close", mark)   # the outputs' first work
    wait_until(mark.exists, proc, timeout=120, what="the outputs")
    assert running_phase(out) == "outputs"
    for _ in range(5):
        proc.send_signal(signal.SIGINT)
    finish(proc)
    assert proc.returncode == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigint", "outputs")
    assert s["steps"] == 4499   # the loop had finished: its figures are all there
    assert len(pd.read_parquet(out / "trajectories.parquet")) == s["trajectory_rows"] == 436895


SLOW_OUTPUTS = """
import sys, time
from pathlib import Path
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.process import isolate
from sumo_platoon.sumo.run.hooks import RunHook
from sumo_platoon.sumo.run import run_scenario, run_succeeded

class Slow(RunHook):
    def after_run(self, p, summary):
        (Path(sys.argv[2]).parent / "hook_sleeps").touch()
        time.sleep(600)   # a hook that never ends its after-run work

read = isolate.Supervisor._read

def _read(self):   # the moment the run's process answers the first signal, for the test
    more = read(self)
    if self.answered and not (Path(sys.argv[2]).parent / "answered").exists():
        (Path(sys.argv[2]).parent / "answered").write_text(repr(self.answered_at))
    return more

isolate.Supervisor._read = _read
s = run_scenario(load_scenario(sys.argv[1]), Path(sys.argv[2]), progress=False, hooks=[Slow()], isolate=True)
sys.exit(0 if run_succeeded(s) else 1)
"""


def test_a_second_signal_ends_a_run_that_hangs_after_answering_the_first(tmp_path):
    import subprocess
    import sys

    from sumo_platoon.sumo.process.isolate import BURST_S, GRACE_S

    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_OUTPUTS, str(ROOT / "tests" / "data" / "short.toml"),
                             str(out)], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: (tmp_path / "hook_sleeps").exists(), proc, what="the hook's after-run work")
    proc.send_signal(signal.SIGTERM)
    answered = tmp_path / "answered"
    wait_until(answered.exists, proc, what="the answer to the first signal")
    # a second signal later than the first one's burst (a time the supervisor's rule sets) means "stop now"
    later = float(answered.read_text()) + BURST_S
    wait_until(lambda: time.monotonic() > later, proc, what="the end of the first signal's burst")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    finish(proc)
    assert GRACE_S <= time.monotonic() - t0 < GRACE_S + 10
    assert proc.returncode == 1
    s = one_run(out)
    assert (s["status"], s["reason"], s["phase"]) == ("interrupted", "sigterm", "outputs")
    assert f"went on {GRACE_S:g} s after a second signal and was killed" in s["cause"]

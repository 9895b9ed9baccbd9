"""Where the wall time goes: the scheduler's and the system calls' record of one run."""
from __future__ import annotations

import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

from harness import Report, WORKZONE, process, run_command
from parts import sumo_reference


# --- where the wall time goes: the scheduler's and the system calls' record of one run -------------
def _perf_sched(cmd: list, work: Path, env=None, cwd=None) -> dict | None:
    """``cmd`` run once while ``perf sched record`` records the machine's scheduler: for each process of the
    command (the command and what it forks) and each of their threads, the seconds on a CPU, waiting for one
    (runnable: preempted, or woken and not yet running), blocked on the disk, and asleep (a child, a pipe, a
    timer)."""
    if shutil.which("perf") is None:
        return None
    data = work / "sched.data"
    rec = subprocess.Popen(["perf", "sched", "record", "-a", "-o", str(data)], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    time.sleep(1.0)   # perf is recording
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=cwd)
    proc.wait()
    wall = time.perf_counter() - t0
    rec.send_signal(signal.SIGINT)
    rec.wait()
    if not data.is_file():
        return None
    forks = subprocess.run(["perf", "script", "-i", str(data), "-F", "event,trace"], capture_output=True,
                           text=True).stdout
    tree = {proc.pid}
    for m in re.finditer(r"sched_process_fork:.*?pid=(\d+).*?child_pid=(\d+)", forks):
        if int(m.group(1)) in tree:
            tree.add(int(m.group(2)))
    hist = subprocess.run(["perf", "sched", "timehist", "-i", str(data), "--state"], capture_output=True,
                          text=True).stdout
    data.unlink(missing_ok=True)
    return {"wall": wall, "processes": _sched_figures(hist, tree, proc.pid)}


def _sched_figures(hist: str, tree: set, root: int) -> dict:
    """Per process and thread of ``tree`` (``perf sched timehist --state`` lines): seconds on a CPU, runnable,
    blocked on the disk, asleep.  A line's wait is the time since the task last left a CPU, in the state it left
    in (R: preempted, D: the disk, S: asleep)."""
    line_re = re.compile(r"\s*[\d.]+\s+\[\d+\]\s+(.+?)\[(\d+)(?:/(\d+))?\]\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)"
                         r"\s+(\S+)")
    lines = []
    for line in hist.splitlines():
        m = line_re.match(line)
        if m and (int(m.group(3) or m.group(2)) in tree or int(m.group(2)) in tree):
            lines.append(m)
    names = {}   # pid -> what the process is
    for m in lines:
        tid, pid, name = int(m.group(2)), int(m.group(3) or m.group(2)), m.group(1).strip()
        if tid == pid:
            names[pid] = "main" if pid == root else "the supervised fork" if name.startswith("python") else name
    per: dict = {}
    left: dict = {}   # tid -> the state it last left a CPU in
    for m in lines:
        tid, pid, name = int(m.group(2)), int(m.group(3) or m.group(2)), m.group(1).strip()
        wait, delay, run = (float(m.group(k)) / 1e3 for k in (4, 5, 6))
        who = names.get(pid, name)
        key = who if tid == pid else f"{who}: thread {name}"
        figures = per.setdefault(key, {"cpu": 0.0, "runnable": 0.0, "disk": 0.0, "asleep": 0.0})
        before = left.get(tid, "S")
        figures["cpu"] += run
        figures["runnable"] += delay + (wait if before.startswith("R") else 0.0)
        figures["disk"] += wait if before.startswith("D") else 0.0
        figures["asleep"] += wait if not before.startswith(("R", "D")) else 0.0
        left[tid] = m.group(7)
    return per


def _strace(cmd: list, work: Path, env=None, cwd=None) -> dict | None:
    """``cmd`` run once under ``strace`` (only the calls below are stopped at): the fsyncs, the process
    lifetimes (netconvert, the supervised fork) and how long each parent took to see its child end."""
    if shutil.which("strace") is None:
        return None
    log = work / "strace.txt"
    calls = "fsync,fdatasync,execve,wait4,clone,clone3,fork,vfork,exit_group"
    t0 = time.perf_counter()
    subprocess.run(["strace", "--seccomp-bpf", "-f", "-ttt", "-T", "-e", f"trace={calls}", "-o", str(log), *cmd],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    fsync: dict = {}
    born, exited, execs, reaped = {}, {}, {}, {}
    owner: dict = {}   # a thread -> the process it belongs to
    root = first = None
    pending = {}   # pid -> (time, text) of a call that another process's line interrupted
    for line in log.read_text().splitlines():
        m = re.match(r"(\d+)\s+([\d.]+)\s+(.*)", line)
        if not m:
            continue
        pid, t, rest = int(m.group(1)), float(m.group(2)), m.group(3)
        if root is None:
            root, first = pid, t
        if rest.startswith("+++ exited"):
            exited[pid] = t
            continue
        if "<unfinished" in rest:
            pending[pid] = (t, rest)
            continue
        if rest.startswith("<... "):
            t, head = pending.pop(pid, (t, ""))
            rest = head + rest
        took = re.search(r"<([\d.]+)>\s*$", rest)
        took = float(took.group(1)) if took else 0.0
        result = re.search(r"\)\s+=\s+(\d+)", rest)
        result = int(result.group(1)) if result else 0
        if rest.startswith(("fsync", "fdatasync")):
            who = owner.get(pid, pid)
            f = fsync.setdefault(who, [0, 0.0, t, t])
            f[0] += 1
            f[1] += took
            f[2], f[3] = min(f[2], t), max(f[3], t + took)
        elif rest.startswith("execve") and pid != root:
            execs[pid] = re.search(r'execve\("([^"]+)"', rest).group(1).rsplit("/", 1)[-1]
        elif rest.startswith(("clone", "fork", "vfork")) and result:
            if "CLONE_THREAD" in rest:
                owner[result] = owner.get(pid, pid)
            else:
                born[result] = t
        elif rest.startswith("wait4") and result:
            reaped[result] = t + took
    kids = [pid for pid in born if pid in exited and pid not in owner]
    return {"wall": wall, "fsync": fsync, "born": born, "exited": exited, "execs": execs, "reaped": reaped,
            "root": root, "children": kids, "first": first}


def part_breakdown(rep: Report, versions: list, work: Path, whole: dict | None) -> None:
    """Where a default run's wall time beyond its CPU time goes: the scheduler's figures of each process of the
    run, and the blocking system calls on its path (one run of each kind, the working tree)."""
    after = versions[0]
    out = work / "breakdown"
    ref = work / "breakdown-ref"
    process(run_command(after, WORKZONE, ref), env=after.env(), cwd=after.path)
    sumo_cmd = sumo_reference(ref, work / "breakdown-sumo", cacc=True, fcd=True)
    shutil.rmtree(out, ignore_errors=True)
    ours = _perf_sched(run_command(after, WORKZONE, out), work, after.env(), after.path)
    theirs = _perf_sched(sumo_cmd, work)
    rows = []
    for label, sched in (("sumo-platoon run", ours), ("plain sumo, CACC + --fcd-output", theirs)):
        if sched is None:
            continue
        for name, f in sorted(sched["processes"].items(), key=lambda kv: -kv[1]["cpu"]):
            if f["cpu"] >= 0.005:
                rows.append([label, name] + [f"{f[k]:.2f}" for k in ("cpu", "runnable", "disk", "asleep")])
        rows.append([label, "wall time of the whole command", f"{sched['wall']:.2f}", "", "", ""])
    if rows:
        rep.table("Where the wall time goes (perf sched, one run each): every process and thread of the command",
                  ["command", "process", "on a CPU [s]", "waiting for a CPU [s]", "blocked on the disk [s]",
                   "asleep [s]"], rows,
                  "Waiting for a CPU is time a process could have run while the machine's other processes held both "
                  "cores (preempted, or woken and not yet running).  Blocked on the disk: a file flushed (fsync) or "
                  "read.  Asleep: waiting for a child (the main process waits for netconvert and for the supervised "
                  "fork, which does the run), a pipe or a timer.  A process's figures add up to its lifetime.")
    traces, rows = {}, []
    for v in versions:
        shutil.rmtree(out, ignore_errors=True)
        traces[v.name] = _strace(run_command(v, WORKZONE, out), work, v.env(), v.path)
        if traces[v.name] is not None:
            rows += [[v.name] + r for r in _strace_rows(traces[v.name])]
    if rows:
        rep.table("Where the wall time goes (strace, one run of each version): the blocking system calls on the "
                  "run's path", ["version", "what", "count", "wall [s]"], rows,
                  "strace stops the process at these calls only (--seccomp-bpf), so the run keeps its pace.  The "
                  "supervised fork runs SUMO, the loop and the outputs; the main process commits the folder (every "
                  "file flushed at once) after it.  The fsyncs' seconds add up those of calls made at the same time.")
    rep.data["breakdown"] = {"sched": {"ours": ours, "sumo": theirs}, "strace": traces}


def _strace_rows(trace: dict) -> list:
    root = trace["root"]
    names = trace["execs"]
    rows = []
    for pid, (count, seconds, first, last) in sorted(trace["fsync"].items()):
        who = "the main process" if pid == root else names.get(pid, "the supervised fork")
        rows.append([f"fsync in {who}: the calls' own time, added up", str(count), f"{seconds:.3f}"])
        rows.append([f"fsync in {who}: from the first call to the end of the last", "", f"{last - first:.3f}"])
    for pid in trace["children"]:
        who = names.get(pid, "the supervised fork")
        life = trace["exited"][pid] - trace["born"][pid]
        rows.append([f"{who}: from its fork to its exit", "1", f"{life:.3f}"])
        if pid in trace["reaped"]:
            rows.append([f"{who}: from its exit until the main process has seen it end", "1",
                         f"{max(0.0, trace['reaped'][pid] - trace['exited'][pid]):.3f}"])
    kids = trace["children"]
    if kids and root in trace["exited"]:
        first_fork = min(trace["born"][p] for p in kids)
        last = max(trace["reaped"].get(p, trace["exited"][p]) for p in kids)
        rows.append(["main process: from its start to its first fork (interpreter, imports, scenario)", "1",
                     f"{first_fork - trace['first']:.3f}"])
        rows.append(["main process: from the last child's end to its own (commit: fsyncs, rename; the report)", "1",
                     f"{trace['exited'][root] - last:.3f}"])
    rows.append(["the whole command under strace", "1", f"{trace['wall']:.3f}"])
    return rows


#: (row label, the stages child's figure) for the where-the-time-goes table, each without the stages inside it

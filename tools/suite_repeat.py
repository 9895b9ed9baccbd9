#!/usr/bin/env python3
"""Run the test suite several times in a row, idle or with the cores kept busy, and report every failure.

    python tools/suite_repeat.py --runs 3               # three runs on an idle machine
    python tools/suite_repeat.py --runs 1 --busy 2      # one run while two processes spin on the CPU
    python tools/suite_repeat.py --runs 1 -- -k signal  # arguments after -- go to pytest

A suite that passes only on a machine of one speed fails on the next one.  This tool is the check: the
same suite, idle and under load.  Each run is the README's test command (``python -m pytest -q``, with the
options ``pyproject.toml`` gives) from the repository's root.  With ``--busy N`` it starts N processes
that spin (``while True: pass``) before the run and ends them after it.  It prints one row per run (wall
time, passed, failed, skipped) and the id and message of every failed test, and exits with 1 when any run
failed.  ``--keep DIR`` keeps each run's JUnit file there (``runK.xml``), with the whole failure text.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPIN = "while True: pass"


def spinners(count: int) -> list[subprocess.Popen]:
    """``count`` processes that keep one core each busy until they are ended."""
    return [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(count)]


def end(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.send_signal(signal.SIGTERM)
    for p in procs:
        p.wait()


def outcome(junit: Path) -> dict:
    """Counts and failed test ids from a pytest JUnit file."""
    counts = {"passed": 0, "failed": 0, "skipped": 0}
    failed = []
    for case in ET.parse(junit).getroot().iter("testcase"):
        name = f"{case.get('classname')}::{case.get('name')}"
        bad = case.find("failure") if case.find("failure") is not None else case.find("error")
        if bad is not None:
            counts["failed"] += 1
            message = " ".join((bad.get("message") or "").split())
            failed.append(f"{name}: {message[:400]}")
        elif case.find("skipped") is not None:
            counts["skipped"] += 1
        else:
            counts["passed"] += 1
    return counts | {"failed_ids": failed}


def one_run(k: int, busy: int, pytest_args: list[str], folder: Path) -> dict:
    junit = folder / f"run{k}.xml"
    load = spinners(busy)
    try:
        t0 = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={junit}",
                               *pytest_args], cwd=ROOT, capture_output=True, text=True)
        wall = time.monotonic() - t0
    finally:
        end(load)
    if not junit.is_file():
        return {"wall": wall, "passed": 0, "failed": 1, "skipped": 0,
                "failed_ids": [f"pytest did not run (exit {done.returncode}): {done.stderr[-300:]}"]}
    return outcome(junit) | {"wall": wall, "exit": done.returncode}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=3, help="runs in a row (default 3)")
    parser.add_argument("--busy", type=int, default=0, help="processes that keep a core busy during each run")
    parser.add_argument("--keep", type=Path, help="keep each run's JUnit XML file in this folder")
    parser.add_argument("pytest_args", nargs="*", help="more arguments for pytest (after --)")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.busy < 0:
        parser.error("--runs must be >= 1 and --busy >= 0")
    rows = []
    with tempfile.TemporaryDirectory(prefix="suite-repeat-") as tmp:
        folder = Path(tmp) if args.keep is None else args.keep
        folder.mkdir(parents=True, exist_ok=True)
        for k in range(1, args.runs + 1):
            print(f"run {k} of {args.runs}, {args.busy} busy process(es), {os.cpu_count()} cores ...",
                  file=sys.stderr, flush=True)
            r = one_run(k, args.busy, args.pytest_args, folder)
            rows.append(r)
            print(f"  {r['wall']:.0f} s: {r['passed']} passed, {r['failed']} failed, {r['skipped']} skipped",
                  file=sys.stderr, flush=True)
    print(f"| run | busy processes | wall [s] | passed | failed | skipped |\n|---|---|---|---|---|---|")
    for k, r in enumerate(rows, 1):
        print(f"| {k} | {args.busy} | {r['wall']:.0f} | {r['passed']} | {r['failed']} | {r['skipped']} |")
    failures = [(k, name) for k, r in enumerate(rows, 1) for name in r["failed_ids"]]
    for k, name in failures:
        print(f"run {k}: FAILED {name}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

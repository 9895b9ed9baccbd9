"""A small capacity study on real SUMO: measured, replayed by plain sumo, resumed after an interruption,
and run on a Dask cluster of separate processes whose worker is killed mid-case."""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from capacity_study import TIMES, write_study
from processes import alive, command_name, cpu_seconds, descendants, start, start_paused, wait_until
from sumo_platoon.analysis.capacity import student_t_quantile
from sumo_platoon.cli import main
from sumo_platoon.experiments.capacity import MEASURES
from sumo_platoon.sumo.prepare.network import sumo_binary

CASES = ["cacc-1.00-seed1", "cacc-1.00-seed2", "human-0.00-seed1", "human-0.00-seed2"]
#: Columns that measure the machine, not the run.
MACHINE = ["cpu_s", "wall_s", "tries", "host", "run_dir"]


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    """The small study (human drivers at share 0, SUMO's CACC at share 1, 2 seeds), run here on 2 workers."""
    tmp = tmp_path_factory.mktemp("capacity")
    path = write_study(tmp / "road")
    out = tmp / "study"
    assert main(["capacity", str(path), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return path, out


def _body(path: Path) -> str:
    """An XML output without SUMO's header comment (it holds the date)."""
    text = path.read_text()
    return text[text.index("-->", text.index("<!--")) + 3:] if "<!--" in text else text


def _cases(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "cases.csv").sort_values("case").reset_index(drop=True)


@pytest.mark.slow
def test_every_case_is_measured_and_each_point_is_the_mean_over_its_seeds(local_study):
    _, out = local_study
    cases = _cases(out)
    assert list(cases["case"]) == CASES
    assert (cases["status"] == "completed").all() and (cases["cpu_s"] > 0).all()
    # a queue formed in every case, and the closure discharged at a flow its one lane can carry
    assert (cases["queue_intervals"] >= 3).all()
    assert cases["discharge_vphpl"].between(300, 3600).all()
    assert (cases["vehicles_arrived"] > 50).all() and (cases["fuel_g_per_vkm"] > 0).all()
    points = pd.read_csv(out / "capacity.csv")
    assert list(points["controller"]) == ["human", "cacc", "cacc"] and list(points["share"]) == [0.0, 0.0, 1.0]
    for _, row in points.iterrows():   # the mean and the Student-t interval of the seeds' values
        who = "human" if row["share"] == 0 else row["controller"]
        v = cases.loc[(cases["controller"] == who) & (cases["share"] == row["share"]), "discharge_vphpl"]
        half = student_t_quantile(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
        assert row["discharge_vphpl"] == pytest.approx(v.mean())
        assert (row["discharge_vphpl_low"], row["discharge_vphpl_high"]) == pytest.approx((v.mean() - half,
                                                                                          v.mean() + half))
    assert set(MEASURES) <= set(points.columns)
    page = (out / "capacity.html").read_text()
    assert page.count("data:image/png;base64,") >= 3 and "queue discharge" in page
    assert (out / "capacity.png").stat().st_size > 10_000
    # capacity read beside its margin: the second figure, and the safety measures in the table of points
    assert (out / "capacity-margin.png").stat().st_size > 10_000
    assert "queue discharge against the share of vehicle-time below 0.8 s" in page
    assert "vehicle-time with a time gap below 0.8 s (ISO 15622)" in page


@pytest.mark.slow
def test_plain_sumo_replays_a_case_from_its_folder(local_study, tmp_path):
    _, out = local_study
    case = out / "cases" / "human-0.00-seed2"
    replay = tmp_path / "replay"
    shutil.copytree(case, replay, ignore=shutil.ignore_patterns("e1.xml", "e2.xml", "tripinfo.xml", "ssm.xml"))
    subprocess.run([sumo_binary("sumo"), "-c", "case.sumocfg"], cwd=replay, check=True, capture_output=True)
    for name in ("e1.xml", "e2.xml", "tripinfo.xml", "ssm.xml"):
        assert _body(replay / name) == _body(case / name), name


@pytest.mark.slow
def test_an_interrupted_study_goes_on_with_its_finished_cases_kept(local_study, tmp_path):
    path, done = local_study
    out = tmp_path / "study"
    shutil.copytree(done, out)
    again, kept = CASES[2:], CASES[:2]   # the human drivers' cases run again, SUMO's CACC's are kept
    for name in again:
        shutil.rmtree(out / "cases" / name)
    stamps = {n: (out / "cases" / n / "record.json").stat().st_mtime_ns for n in kept}
    mark = tmp_path / "held"
    # the second case to run is held as it starts (its spec, an argument, names its folder)
    proc = start_paused(["capacity", str(path), "--out", str(out), "--workers", "1", "--no-progress"],
                        "sumo_platoon.experiments.capacity:run_capacity_case", mark, only=f"{os.sep}{again[1]}'")
    wait_until(mark.exists, proc, 300, "the second case")
    assert (out / "cases" / again[0] / "record.json").is_file()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "interrupted" in err
    state = json.loads((out / "study.json").read_text())
    assert state["interrupted"].startswith("interrupted by the user") and state["done"] == 3
    assert not (out / "cases" / again[1]).exists()
    assert not list((out / "cases").glob(".*.try-*"))   # an interrupted try leaves nothing
    stamps[again[0]] = (out / "cases" / again[0] / "record.json").stat().st_mtime_ns
    assert main(["capacity", str(path), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    assert {n: (out / "cases" / n / "record.json").stat().st_mtime_ns for n in stamps} == stamps
    assert json.loads((out / "study.json").read_text())["skipped"] == 3
    pd.testing.assert_frame_equal(_cases(out).drop(columns=MACHINE), _cases(done).drop(columns=MACHINE))


def _one_case(tmp_path: Path, long: bool = False) -> dict:
    """The spec of one case of human drivers (``long``: its demand goes on for 10**5 s, a case SUMO is far from
    finishing when a test signals it), with the study's inputs in place."""
    from sumo_platoon.experiments.capacity import case_specs, plan_study
    from sumo_platoon.scenario.study import load_study

    path = write_study(tmp_path / "road", controllers='["human"]', shares="[0.0]",
                       times="[0.0, 90.0, 100000.0]" if long else TIMES)
    plan = plan_study(load_study(path))
    spec = case_specs(plan, tmp_path / "study", seeds=[1])[0]
    (tmp_path / "study" / "inputs").mkdir(parents=True)
    (tmp_path / "study" / "inputs" / "network.net.xml").write_bytes(plan.net_xml)
    return spec


def test_a_case_whose_sumo_is_signalled_is_interrupted_not_completed(tmp_path):
    """SUMO ends its outputs and exits with status 0 on SIGTERM, as if its simulation had ended: the case is
    interrupted (nothing kept, run again by the next run of the study), never a completed case of half a run."""
    import threading

    from sumo_platoon.experiments.capacity import run_capacity_case

    spec = _one_case(tmp_path, long=True)
    result = {}
    worker = threading.Thread(target=lambda: result.update(run_capacity_case(spec)))
    worker.start()
    sumo: list[int] = []
    # SUMO steps once it has spent CPU time: loading this road takes milliseconds, the case takes minutes
    wait_until(lambda: sumo or sumo.extend(p for p in descendants(os.getpid()) if command_name(p) == "sumo"),
               worker, 60, "SUMO to start")
    wait_until(lambda: cpu_seconds(sumo[0]) >= 0.5, worker, 60, "SUMO to step")
    os.kill(sumo[0], signal.SIGTERM)
    worker.join(60)
    assert result["status"] == "interrupted" and "before the case's end at 100000 s" in result["error"]
    assert not (tmp_path / "study" / "cases" / spec["case"]).exists()
    assert not list((tmp_path / "study" / "cases").glob(".*.try-*"))


def test_a_case_is_completed_only_when_sumos_outputs_reach_its_end(tmp_path, monkeypatch):
    """Exit status 0, and no word of an interrupt in SUMO's log, are not enough: a SUMO that stopped at 100 s of
    the case's 300 s gives an interrupted case, and a stored case whose outputs end early is not a finished one."""
    from sumo_platoon.experiments import capacity
    from sumo_platoon.experiments.capacity import finished_record, run_capacity_case

    spec = _one_case(tmp_path)
    whole = capacity.run_sumo
    monkeypatch.setattr(capacity, "run_sumo", lambda spec, folder, children: capacity.run_command(
        [sumo_binary("sumo"), "-c", capacity.CONFIG, "--end", "100"], folder, children))
    cut = run_capacity_case(spec)
    assert cut["status"] == "interrupted" and "SUMO's outputs end at t = 100 s" in cut["error"]
    assert not (tmp_path / "study" / "cases" / spec["case"]).exists()
    monkeypatch.setattr(capacity, "run_sumo", whole)
    done = run_capacity_case(spec)
    assert done["status"] == "completed" and finished_record(spec)["identity"] == spec["identity"]
    # the same case as sumo_platoon 0.3.0 kept it after a signal: the statistics of part of the run
    log = Path(spec["out_dir"]) / "sumo.log"
    log.write_text(log.read_text().replace("Simulation ended at time: 300.00", "Simulation ended at time: 190.40"))
    assert finished_record(spec) is None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listens(address: str) -> bool:
    """Whether something accepts TCP connections at ``tcp://host:port``."""
    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=1.0).close()
    except OSError:
        return False
    return True


def _dask(*args, log: Path) -> subprocess.Popen:
    return subprocess.Popen([str(Path(sys.executable).parent / "dask"), *args], stdout=log.open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def _sumo_below(pids) -> list[tuple[int, int]]:
    """(worker process, SUMO) pairs: a SUMO process below one of ``pids`` and the process that started it."""
    out = []
    for top in pids:
        for p in descendants(top):
            if command_name(p) == "sumo":
                parent = int(Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[1])
                out.append((parent, p))
    return out


@pytest.mark.slow
def test_a_study_on_a_dask_cluster_runs_again_the_case_whose_worker_died(local_study, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    _, local = local_study
    path = write_study(tmp_path / "road", controllers='["human"]', shares="[0.0]")   # the same human cases
    address = f"tcp://127.0.0.1:{_free_port()}"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard",
                   log=tmp_path / "scheduler.log")]
    try:
        wait_until(lambda: _listens(address), procs[0], 60, "the scheduler to listen")
        procs += [_dask("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                        "--local-directory", str(tmp_path / f"w{k}"), log=tmp_path / f"worker{k}.log")
                  for k in range(2)]
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / "study"
        cmd = start(["capacity", str(path), "--out", str(out), "--scheduler", address, "--no-progress"])
        found: list = []
        wait_until(lambda: found.extend(_sumo_below([p.pid for p in procs[1:]])) or found, cmd, 180,
                   "a case to start on a worker")
        worker, sumo = found[0]
        os.kill(sumo, signal.SIGSTOP)   # held mid-case, so that it cannot finish before its worker dies
        case = Path(f"/proc/{sumo}/cwd").resolve().name   # .NAME.try-XXXX
        os.kill(worker, signal.SIGKILL)
        _, err = cmd.communicate(timeout=600)
        assert cmd.returncode == 0, err
        assert not alive(sumo)   # its SUMO died with the worker
        name = case[1:].split(".try-")[0]
        record = json.loads((out / "cases" / name / "record.json").read_text())
        assert record["status"] == "completed" and record["tries"] == 2 and record["pid"] != worker
        # the cluster measures what this machine measured, case by case
        humans = _cases(local).iloc[2:].reset_index(drop=True)
        pd.testing.assert_frame_equal(_cases(out).drop(columns=MACHINE), humans.drop(columns=MACHINE))
        state = json.loads((out / "study.json").read_text())
        assert (state["done"], state["failed"], state["running"], state["left"]) == (2, 0, 0, 0)
        assert state["workers"] == 2
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


#: A user's law in a file next to the study file: the example ACC, each call counted in the file $LAW_CALLS.
MYLAW = """import os

from sumo_platoon.control.laws import linear_acc


def acc(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain=1.0, spacing_gain=1.0):
    with open(os.environ["LAW_CALLS"], "a") as f:
        f.write(f"{len(x)}\\n")
    return linear_acc(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain)
"""


@pytest.fixture(scope="module")
def law_study(tmp_path_factory):
    """The small study, five minutes long, with the paper's law and a user's law (``mylaw:acc``, next to the
    study file) each driving half of the vehicles (2 seeds), on 2 workers."""
    tmp = tmp_path_factory.mktemp("capacity_law")
    path = write_study(tmp / "road", controllers='["human", "paper", "mylaw:acc"]', shares="[0.0, 0.5]",
                       times="[0.0, 100.0, 300.0]")
    (tmp / "road" / "mylaw.py").write_text(MYLAW)
    os.environ["LAW_CALLS"] = str(tmp / "calls.txt")
    out = tmp / "study"
    assert main(["capacity", str(path), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return path, out


@pytest.mark.slow
def test_the_paper_s_law_drives_its_share_and_sumo_s_own_outputs_stay_in_the_case(law_study):
    from sumo_platoon.io.summary import read_summary

    _, out = law_study
    cases = _cases(out).set_index("case")
    law = cases.loc[["paper-0.50-seed1", "paper-0.50-seed2"]]
    assert (law["status"] == "completed").all() and (law["queue_intervals"] >= 3).all()
    assert law["discharge_vphpl"].between(300, 3600).all() and (law["fuel_g_per_vkm"] > 0).all()
    for name in law.index:
        case = out / "cases" / name
        for f in ("e1.xml", "e2.xml", "ssm.xml", "emissions.xml", "edgedata.xml", "tripinfo.xml", "sumo.log"):
            assert (case / f).stat().st_size > 200, f   # what case.sumocfg names, written where it says
        summary = read_summary(case / "run" / "summary.json")
        assert summary["status"] == "completed"
        types = [t.split("@")[0] for t in re.findall(r'vType="([^"]+)"', (case / "tripinfo.xml").read_text())]
        # the law drove exactly the vehicles of the controller's vType: about half of them at share 0.5
        assert types.count("paper") == summary["automation"]["vehicles"]
        assert types.count("human") == summary["automation"]["human_vehicles"]
        assert 0.35 < types.count("paper") / len(types) < 0.65
        command = (case / "run" / "sumo_command.txt").read_text()
        assert "--collision.action warn" in command and "--time-to-teleport -1" in command
        assert cases.loc[name, "collisions"] == summary["collisions"] == 0
    points = pd.read_csv(out / "capacity.csv")
    assert list(points["controller"]) == ["human", "paper", "paper", "mylaw:acc", "mylaw:acc"]
    assert list(points["share"]) == [0.0, 0.0, 0.5, 0.0, 0.5]


@pytest.mark.slow
def test_a_users_law_drives_its_share_from_the_study_files_folder(law_study):
    from sumo_platoon.io.summary import read_summary

    path, out = law_study
    cases = _cases(out).set_index("case")
    mine = cases.loc[["mylaw-acc-0.50-seed1", "mylaw-acc-0.50-seed2"]]
    assert (mine["status"] == "completed").all() and (mine["collisions"] == 0).all()
    assert (mine["queue_intervals"] >= 1).all()         # the demand above the closure's capacity queues
    calls = 0
    for name in mine.index:
        summary = read_summary(out / "cases" / name / "run" / "summary.json")
        assert summary["law"] == "mylaw:acc" and summary["automation"]["vehicles"] > 50
        assert 'law = "mylaw:acc"' in (out / "cases" / name / "scenario.toml").read_text()
        calls += summary["steps"]
    assert len((path.parent.parent / "calls.txt").read_text().splitlines()) >= calls   # once a step at least
    # the law and the paper's law at the same share drive differently
    paper = cases.loc[["paper-0.50-seed1", "paper-0.50-seed2"]]
    assert not np.allclose(mine["travel_time_s"].to_numpy(), paper["travel_time_s"].to_numpy())


def test_a_users_law_case_runs_again_when_its_file_changes(tmp_path):
    from sumo_platoon.experiments.capacity import case_specs, plan_study
    from sumo_platoon.scenario.study import load_study

    path = write_study(tmp_path / "road", controllers='["human", "mylaw_changes:acc"]', shares="[0.0, 0.5]")
    law = tmp_path / "road" / "mylaw_changes.py"
    law.write_text(MYLAW)
    before = {s["case"]: s["identity"] for s in case_specs(plan_study(load_study(path)), tmp_path / "out")}
    law.write_text(MYLAW + "\n# a change\n")
    after = {s["case"]: s["identity"] for s in case_specs(plan_study(load_study(path)), tmp_path / "out")}
    assert [c for c in before if before[c] != after[c]] == ["mylaw_changes-acc-0.50-seed1",
                                                            "mylaw_changes-acc-0.50-seed2"]


@pytest.mark.slow
def test_a_law_case_whose_run_fails_is_failed_with_its_cause_in_one_line(law_study, tmp_path):
    from sumo_platoon.experiments.capacity import DETECTORS, case_specs, plan_study, run_capacity_case
    from sumo_platoon.scenario.study import load_study

    path, _ = law_study
    plan = plan_study(load_study(path))
    spec = next(s for s in case_specs(plan, tmp_path, points=[("paper", 0.5)], seeds=[1]))
    (tmp_path / "inputs").mkdir()
    (tmp_path / "inputs" / "network.net.xml").write_bytes(plan.net_xml)   # where the study puts it
    # a loop on a lane the network does not have: the run's checks pass, SUMO refuses it as it loads
    spec["files"][DETECTORS] = spec["files"][DETECTORS].replace('lane="zone_0"', 'lane="nowhere_0"', 1)
    record = run_capacity_case(spec)
    assert record["status"] == "failed" and record["measures"] == {}
    assert record["error"].startswith("sumo-platoon run exited with status") and "\n" not in record["error"]
    assert "sumo_error" in record["error"] and "nowhere_0" in record["error"]
    assert "Traceback" not in record["error"]
    assert (tmp_path / "cases" / spec["case"] / "run" / "summary.json").is_file()   # kept, to see why

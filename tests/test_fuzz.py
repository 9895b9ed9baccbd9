"""Property-based fuzzing of scenario files, ``--set`` values and sweep files: every input gives a clear
error or a clean run, never a traceback, a hang or a folder that says more than it holds.

CI runs few examples; ``SUMO_PLATOON_FUZZ_EXAMPLES=400 pytest tests/test_fuzz.py`` runs more of each.
"""
import json
import math
import os
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sumo_platoon.cli import main
from sumo_platoon.scenario import TABLES as SCHEMA_TABLES, keys_of

from conftest import SHORT, dump_toml, scenario_dict
from processes import one_run
from sumo_platoon.io.trajectories import read_trajectories


def examples(ci: int) -> int:
    """``ci`` examples, or as many as SUMO_PLATOON_FUZZ_EXAMPLES asks."""
    return int(os.environ.get("SUMO_PLATOON_FUZZ_EXAMPLES", ci))


#: The suite's examples are the same on every run (derandomize): a new example found by chance must not block
#: a landing that did not touch what it finds.  A deep search (SUMO_PLATOON_FUZZ_EXAMPLES) draws new ones.
FUZZ = dict(deadline=None, derandomize="SUMO_PLATOON_FUZZ_EXAMPLES" not in os.environ,
            suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

WEIRD = st.one_of(
    st.integers(-10**12, 10**12),
    st.sampled_from([0, 1, -1, 2**63 - 1, 10**9]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-9, 1e308, -1e308, math.inf, -math.inf, math.nan, 0.0005, 0.5, 1.0]),
    st.text(max_size=12),
    st.sampled_from(["", "ünïcödé", "泡", "zone", "euler", "ballistic", "stop", "paper", "a\"b", "\\"]),
    st.booleans(),
    st.lists(st.one_of(st.text(max_size=5), st.integers(-5, 5)), max_size=3),
    st.fixed_dictionaries({"vehicle": st.integers(-2, 12), "dx": st.floats(-50, 50)}),
)

TABLES = ["simulation", "network", "route", "platoon", "profile", "controller", "output"]
KEYS = {"simulation": ["step_length", "end", "integrator", "seed", "on_collision"],
        "network": ["nodes", "edges", "net"], "route": ["edges"],
        "platoon": ["id", "vehicles", "time_headway", "speed", "leader_position", "lane", "vehicle_length",
                    "perturbations"],
        "profile": ["ramp_length"], "controller": ["model"], "output": ["parquet", "log_every"]}

mutation = st.one_of(
    st.tuples(st.just("drop_table"), st.sampled_from(TABLES), st.none()),
    st.tuples(st.just("drop_key"), st.sampled_from([f"{t}.{k}" for t in KEYS for k in KEYS[t]]), st.none()),
    st.tuples(st.just("set"), st.sampled_from([f"{t}.{k}" for t in KEYS for k in KEYS[t]]), WEIRD),
    st.tuples(st.just("set"), st.sampled_from(["platoon.speedd", "simulaton.end", "extra.x", "route.lane"]), WEIRD),
    st.tuples(st.just("set"), st.sampled_from(["platoon.vehicles"]), st.sampled_from([1, 2, 35, 36, 100_001])),
    st.tuples(st.just("set"), st.sampled_from(["profile.ramp_length"]), st.sampled_from([0.0, 1.0, 10.0, 1e6])),
    st.tuples(st.just("set"), st.sampled_from(["route.edges"]), st.sampled_from([[], ["zone"], ["up", "up"]])),
)


def mutate(data, mutations):
    for op, key, value in mutations:
        if op == "drop_table":
            data.pop(key, None)
            continue
        table, _, name = key.partition(".")
        tab = data.setdefault(table, {})
        if not isinstance(tab, dict):
            continue
        if op == "drop_key":
            tab.pop(name, None)
        else:
            tab[name] = value
    return data


def toml_safe(v):
    """TOML cannot hold integers beyond 64 bits or NaN keys; keep the rest as it is."""
    return not (isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 2**63)


@settings(max_examples=examples(60), **FUZZ)
@pytest.mark.slow
@given(st.lists(mutation, min_size=1, max_size=4))
def test_fuzzed_scenarios_never_crash(tmp_path_factory, capsys, mutations):
    if not all(toml_safe(v) for _, _, v in mutations):
        return
    tmp = tmp_path_factory.mktemp("fuzz")
    data = mutate(scenario_dict(), mutations)
    sc = tmp / "scenario.toml"
    sc.write_text(dump_toml(data), encoding="utf-8")
    out = tmp / "out"
    code = main(["run", str(sc), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code in (0, 1, 2)
    assert "Traceback" not in err
    check_outcome(code, err, out)
    assert not list(tmp.rglob("*.part"))


def check_outcome(code: int, err: str, out: Path) -> None:
    """Exit 2: only error lines and no run folder; else one run in the folder whose status says how it ended."""
    assert code in (0, 1, 2), err
    assert "Traceback" not in err, err
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert lines and all(ln.startswith("error: ") for ln in lines), err
        assert not out.exists()
    else:
        summary = one_run(out)
        # a bug in the run's (forked) process shows here, not on this process's stderr
        assert summary.get("reason") not in ("error", "crashed"), summary["cause"]
        if summary["status"] == "completed":
            read_trajectories(out)


#: Every scenario key as --set names it, and some that no scenario has.
DOTTED = sorted(f"{t}.{k}" for t, table in SCHEMA_TABLES.items() for k in keys_of(table))
ODD_KEYS = ["simulation.end.x", "platoon", "platoon.vehicles.n", "nowhere.key", "platoon..vehicles", ".end",
            "platoons", "detectors.list", "route.edges", "controller.overrides", "sensor", "simulaton.end"]
SET_VALUE = st.one_of(
    st.sampled_from(["0", "-1", "1e308", "-1e308", "nan", "inf", "1e-9", "2147483648", "true", "[]", "[1, 2]",
                     '"x"', '"a,b"', "{}", "{ vehicle = 3, dx = 1e300 }", '[{ position = 800.0, id = "a<b" }]',
                     '["up", "zone"]', "0.05", "3.0", "12", "[1, 11]", '"ballistic"', '"stop"', "", "=", "[",
                     "'unterminated"]),
    st.integers(-10**6, 10**6).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12),
)


@settings(max_examples=examples(30), **FUZZ)
@pytest.mark.slow
@given(st.lists(st.tuples(st.sampled_from(DOTTED + ODD_KEYS), SET_VALUE), min_size=1, max_size=3))
def test_fuzzed_set_values_never_crash(tmp_path_factory, capsys, assignments):
    tmp = tmp_path_factory.mktemp("set")
    out = tmp / "out"
    args = ["run", str(SHORT), "--out", str(out), "--no-progress", "--set", "simulation.end=10.0"]
    for key, value in assignments:
        args += ["--set", f"{key}={value}"]
    code = main(args)
    check_outcome(code, capsys.readouterr().err, out)
    assert not list(tmp.rglob("*.part"))


def toml_text(v) -> str:
    """A value as TOML (what the conftest writer does, for one value)."""
    return dump_toml({"t": {"v": v}}).splitlines()[1][len("v = "):]


SWEEP_VALUE = st.one_of(st.sampled_from([0, 1, -1, 0.0, 0.5, 1.0, 1.2, 3.0, 1e308, "x", "", True, [], [1, 2],
                                         {"vehicle": 3, "dx": 1.0}, 2**40]),
                        st.floats(allow_nan=False, allow_infinity=False, width=32), st.text(max_size=5))
SWEEP_KEY = st.sampled_from(["platoon.time_headway", "platoon.vehicles", "profile.ramp_length", "controller.model",
                             "simulation.step_length", "platoon.speed", "platoon.time_headwy", "simulation.end.x",
                             "sensor.delay", "platoon.perturbations", "output.log_every", "nowhere.key"])


@st.composite
def sweep_texts(draw) -> str:
    lines = [draw(st.sampled_from([f'scenario = "{SHORT}"'] * 4 + ['scenario = "missing.toml"', "scenario = 5", "",
                                                                   "workers = 2"]))]
    lines += ["[set]", "simulation.end = 1.0", "detectors.enabled = false"]
    for key, value in draw(st.lists(st.tuples(SWEEP_KEY, SWEEP_VALUE), max_size=1)):
        lines.append(f"{key} = {toml_text(value)}")
    lines.append("[grid]")
    for key in draw(st.lists(SWEEP_KEY, max_size=2, unique=True)):
        values = draw(st.one_of(st.lists(SWEEP_VALUE, min_size=1, max_size=2), SWEEP_VALUE))
        lines.append(f"{key} = {toml_text(values)}")
    for _ in range(draw(st.integers(0, 2))):
        lines.append("[[cases]]")
        for key, value in draw(st.lists(st.tuples(SWEEP_KEY, SWEEP_VALUE), min_size=1, max_size=1)):
            lines.append(f"{key} = {toml_text(value)}")
    return "\n".join(lines) + "\n"


@settings(max_examples=examples(12), **FUZZ)
@pytest.mark.slow
@given(st.one_of(sweep_texts(), st.text(max_size=40)))
def test_fuzzed_sweep_files_never_crash(tmp_path_factory, capsys, text):
    tmp = tmp_path_factory.mktemp("sweep")
    sweep = tmp / "sweep.toml"
    sweep.write_text(text, encoding="utf-8")
    out = tmp / "out"
    code = main(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "2"])
    captured = capsys.readouterr()
    assert code in (0, 1, 2) and "Traceback" not in captured.err, captured.err
    if code == 2:
        assert all(ln.startswith(("error: ", "sumo-platoon: error: ")) for ln in captured.err.splitlines() if ln.strip())
        assert not out.exists()
        return
    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == json.loads((out / "sweep.json").read_text())["cases"]
    for _, row in table.iterrows():
        if Path(row["run_dir"], "summary.json").exists():
            assert one_run(Path(row["run_dir"]))["status"] == row["status"]
        else:
            assert row["status"] != "completed" and row["error"]
    assert not list(tmp.rglob("*.part"))

"""Property-based fuzzing of scenario files: every input gives a clear error or a clean run."""
import pytest
import json
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sumo_platoon.cli import main

from conftest import dump_toml, scenario_dict
from sumo_platoon.io.trajectories import read_trajectories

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


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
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
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert lines and all(ln.startswith("error: ") for ln in lines), err
        assert not (out / "summary.json").exists()
    else:
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] in ("completed", "collision", "sumo_error")
        read_trajectories(out)
    assert not list(tmp.rglob("*.part"))

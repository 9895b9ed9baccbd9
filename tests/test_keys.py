"""Every key of how a vehicle is driven, for both kinds of controlled vehicle (docs/reference/keys.md).

A cell whose key acts must change the trajectories when the key changes; a refused cell must give its one
``error:`` line.  Which cells act and which are refused is read from the schema (``Key.platoons``,
``Key.traffic``), so the table the reference shows is the table tested.  The roads are tiny and the runs short.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories
from sumo_platoon.scenario.loader import DRIVING_TABLES
from sumo_platoon.scenario.schema import ARRAY_TABLES, SCRIPT_TABLES, TABLES, keys_of
from sumo_platoon.sumo.prepare.network import build_network

DATA = Path(__file__).resolve().parent / "data"

#: key -> (the value that changes it, the other keys it needs to act[, the kinds the case is for]); a second
#: entry where the refusal depends on the value (``spacing_law``: "linear" is refused in traffic, "tanh" acts)
#: or on another key (``action_step_length`` acts with one of SUMO's models; with [automation] a model is
#: refused, so that case is the platoons' only).
PREDICTOR = {"sensor.delay": 0.3, "sensor.compensation": "predictor"}
NOISY_PREDICTOR = PREDICTOR | {"sensor.gap_noise": 0.2, "sensor.speed_noise": 0.1}
V2V = PREDICTOR | {"v2v.enabled": True}
CASES = {
    "controller.model": [("krauss", {})],
    "controller.law": [("laws_for_tests:cruise", {})],
    "controller.speed_law": [("tanh", {"controller.speed_scale": 0.3})],
    "controller.speed_gain": [(2.0, {})],
    "controller.speed_scale": [(0.3, {"controller.speed_law": "saturated"})],
    "controller.spacing_law": [("tanh", {}), ("linear", {}, ("traffic",))],
    "controller.spacing_gain": [(2.0, {})],
    "controller.spacing_scale": [(0.3, {"controller.spacing_law": "saturated"})],
    "controller.spacing_policy": [("standstill", {})],
    "controller.standstill_distance": [(4.0, {"controller.spacing_policy": "standstill"})],
    "controller.discretization": [("step_exact", {})],
    "controller.overrides": [([{"vehicle": 2, "speed_gain": 3.0, "spacing_gain": 3.0}], {})],
    "controller.action_step_length": [(0.5, {"controller.model": "krauss"}, ("platoons",)), (0.5, {})],
    "controller.initial_state": [("equilibrium", {"controller.model": "krauss"}, ("platoons",)), ("equilibrium", {})],
    "actuator.max_accel": [(0.3, {})],
    "actuator.max_decel": [(0.3, {})],
    "actuator.lag": [(0.5, {})],
    "sensor.gap_noise": [(0.5, {})],
    "sensor.speed_noise": [(0.3, {})],
    "sensor.delay": [(0.3, {})],
    "sensor.seed": [(5, {"sensor.gap_noise": 0.5})],
    "sensor.compensation": [("predictor", {"sensor.delay": 0.3})],
    "sensor.jerk_psd": [(20.0, NOISY_PREDICTOR)],
    "sensor.model_accel_psd": [(1.0, NOISY_PREDICTOR)],
    "v2v.enabled": [(True, PREDICTOR)],
    "v2v.rate": [(2.0, V2V)],
    "v2v.latency": [(0.5, V2V)],
    "v2v.loss_rate": [(0.4, V2V | {"v2v.burst_length": 2.0})],
    "v2v.burst_length": [(4.0, V2V | {"v2v.loss_rate": 0.4})],
    "v2v.seed": [(3, V2V | {"v2v.loss_rate": 0.4, "v2v.burst_length": 2.0})],
    "profile.ramp_length": [(300.0, {})],
    "profile.limit_change_time": [(8.0, {})],
}

KINDS = ("platoons", "traffic")


def cells():
    for dotted, cases in CASES.items():
        table, name = dotted.split(".")
        for case in cases:
            value, context, kinds = (*case, KINDS)[:3]
            for kind in kinds:
                yield pytest.param(kind, table, name, value, context, id=f"{kind}-{dotted}={value}"
                                   + ("" if not context else "+" + ",".join(sorted(context))))


def test_every_key_of_how_a_vehicle_is_driven_has_its_cells():
    declared = {f"{t}.{k}" for t in DRIVING_TABLES for k in keys_of(TABLES[t])}
    assert declared == set(CASES)


@pytest.fixture(scope="module")
def roads(tmp_path_factory):
    """A one-lane 20 -> 10 m/s drop for a platoon (a speed sign drops the first edge to 15 m/s at t = 5 s), and
    for a flow of automated vehicles."""
    d = tmp_path_factory.mktemp("roads")
    one = build_network(DATA / "short.nod.xml", DATA / "short.edg.xml", d / "one.net.xml")
    common = ('[simulation]\nstep_length = 0.1\nseed = 1\n[route]\nedges = ["up", "zone", "down"]\n'
              '[profile]\nramp_length = 500.0\n[detectors]\nenabled = false\n[output]\nparquet = false\n')
    platoons = d / "platoons.toml"
    platoons.write_text(common + f'[network]\nnet = "{one}"\n'
                        + "[platoon]\nvehicles = 3\ntime_headway = 1.0\nleader_position = 900.0\n"
                        "perturbations = [{vehicle = 2, dx = -4.0, dv = -2.0}, {vehicle = 3, dx = 3.0, dv = -1.0}]\n"
                        f'[traffic]\nadditional = ["{DATA / "vss_up.add.xml"}"]\n')
    flow = d / "flow.rou.xml"   # 2 s apart, 700 m before the drop: platoons form and meet the ramp
    flow.write_text('<routes><vType id="car" length="4.5" maxSpeed="30" sigma="0.5"/>'
                    '<route id="through" edges="up zone down"/><flow id="bg" type="car" route="through" begin="0" '
                    'end="20" vehsPerHour="1800" departPos="800" departSpeed="max"/></routes>\n')
    traffic = d / "traffic.toml"
    traffic.write_text(common + f'[network]\nnet = "{one}"\n[traffic]\nroutes = ["{flow}"]\n'
                       '[automation]\nvtypes = ["car"]\n')
    return {"platoons": (platoons, "simulation.end=15.0"), "traffic": (traffic, "simulation.end=35.0")}


def toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join("{" + ", ".join(f"{k} = {toml(v)}" for k, v in entry.items()) + "}"
                               for entry in value) + "]"
    return repr(value)


_RUNS: dict = {}


def run(roads, tmp_path_factory, kind: str, sets: dict, capsys=None):
    """The trajectories (time, id, x, speed) of one short run; or the error lines when it is refused."""
    key = (kind, tuple(sorted((k, json.dumps(v)) for k, v in sets.items())))
    if key in _RUNS:
        return _RUNS[key]
    scenario, end = roads[kind]
    out = tmp_path_factory.mktemp("run")
    args = ["run", str(scenario), "--out", str(out / "r"), "--no-progress", "--set", end]
    for k, v in sets.items():
        args += ["--set", f"{k}={toml(v)}"]
    code = main(args)
    if code == 2:
        result = None
    else:
        assert code == 0
        t = read_trajectories(out / "r", ["time", "vehicle", "x", "speed"])
        result = t.sort_values(["vehicle", "time"]).reset_index(drop=True)
    _RUNS[key] = result
    return result


def same_trajectories(a, b) -> bool:
    """The same vehicles at the same times, at the same places and speeds (to 1e-9)."""
    return a.shape == b.shape and bool(np.all(a["vehicle"].to_numpy() == b["vehicle"].to_numpy())) and np.allclose(
        a[["x", "speed"]].to_numpy(float), b[["x", "speed"]].to_numpy(float), rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind, table, name, value, context", list(cells()))
def test_each_cell_acts_or_is_refused_with_its_reason(roads, tmp_path_factory, capsys, kind, table, name, value,
                                                      context):
    spec = keys_of(TABLES[table])[name]
    refusal = getattr(spec.key, kind)
    tables = {"controller": {"model": context.get("controller.model", "paper")}}
    refused = refusal is not None and refusal.applies(value, spec.key.default, tables)
    sets = dict(context) | {f"{table}.{name}": value}
    capsys.readouterr()
    changed = run(roads, tmp_path_factory, kind, sets)
    err = capsys.readouterr().err
    if refused:
        assert changed is None, f"[{table}].{name} = {value!r} ran in {kind}: it must be refused"
        assert err.count("error:") == 1 and f"[{table}].{name}: {refusal.why}" in err, err
        return
    assert changed is not None, f"[{table}].{name} = {value!r} was refused in {kind}: {err}"
    base = run(roads, tmp_path_factory, kind, dict(context))
    assert base is not None
    assert not same_trajectories(base, changed), \
        f"[{table}].{name} = {value!r} does not change the trajectories in {kind}"


#: table -> (dotted key, value, the other keys it needs to act in each kind): the leader brakes gently from t = 3 s; a
#: car at 5 m/s ahead of the platoon's leader (seen on its radar) and of the flow's first car.
SCRIPT_CASES = {
    "script": ("script.segments", [{"at": 3.0, "accel": -0.5}], {"platoons": {}, "traffic": {}}),
    "scripted": ("scripted", [{"position": 1000.0, "speed": 5.0}],
                 {"platoons": {"platoon.leader": "radar"}, "traffic": {}}),
}


def test_every_table_of_scripted_vehicles_has_its_cells():
    assert set(SCRIPT_CASES) == set(SCRIPT_TABLES)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("table", sorted(SCRIPT_CASES))
def test_each_table_of_scripted_vehicles_acts_or_is_refused_with_its_reason(roads, tmp_path_factory, capsys, kind,
                                                                           table):
    dotted, value, contexts = SCRIPT_CASES[table]
    refusal = SCRIPT_TABLES[table][KINDS.index(kind)]
    context = contexts[kind]
    capsys.readouterr()
    changed = run(roads, tmp_path_factory, kind, dict(context) | {dotted: value})
    err = capsys.readouterr().err
    shown = f"[[{table}]]" if table in ARRAY_TABLES else f"[{table}]"
    if refusal is not None:
        assert changed is None and err.count("error:") == 1 and f"{shown}: {refusal.why}" in err, err
        return
    assert changed is not None, f"{shown} was refused in {kind}: {err}"
    base = run(roads, tmp_path_factory, kind, dict(context))
    assert base is not None and not same_trajectories(base, changed), \
        f"{shown} does not change the trajectories in {kind}"


def test_a_member_that_loses_v2v_drives_on_its_radar_with_the_heads_headway(roads, tmp_path):
    """A CACC falls back to ACC: while a member's messages are missing it keeps head_headway on its radar; the
    log says when (platoons.csv's degrade and recover, the estimate column) and the summary how often."""
    scenario, end = roads["traffic"]
    runs = {}
    for name, loss in (("lossless", []), ("lossy", ["v2v.loss_rate=0.5", "v2v.burst_length=20.0"])):
        args = ["run", str(scenario), "--out", str(tmp_path / name), "--no-progress", "--set", end,
                "--set", "simulation.end=60.0"]
        for s in [f"{k}={toml(v)}" for k, v in V2V.items()] + loss:
            args += ["--set", s]
        assert main(args) == 0
        runs[name] = tmp_path / name
    summary = {n: json.loads((d / "summary.json").read_text())["automation"] for n, d in runs.items()}
    assert summary["lossy"]["v2v_degraded_steps"] > 100 and summary["lossless"]["v2v_degraded_steps"] == 0
    events = (runs["lossy"] / "platoons.csv").read_text().splitlines()
    degraded = [line.split(",") for line in events if ",degrade," in line]
    assert degraded and all(line[4] == "v2v lost" for line in degraded)
    t = read_trajectories(runs["lossy"], ["time", "vehicle", "estimate", "headway"])
    first = t[(t["vehicle"] == degraded[0][2]) & np.isclose(t["time"], float(degraded[0][0]))]
    assert list(first["estimate"]) == ["radar"]
    members = {n: read_trajectories(d, ["time", "headway"]) for n, d in runs.items()}
    late = {n: m[(m["time"] > 40.0) & m["headway"].notna()]["headway"].median() for n, m in members.items()}
    assert late["lossless"] < 1.1 and late["lossy"] > 1.5   # T = 1 s with V2V; towards head_headway = 2 s without

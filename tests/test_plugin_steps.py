"""The plugin in a user's own loop: arrivals and vanished members inside step(), one lane, the route file."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import DATA
from sumo_platoon import attach_platoon, write_platoon_routes
from sumo_platoon.sumo.kernel import SumoError
from sumo_platoon.sumo.prepare.network import build_network, sumo_binary

ROUTE = ["up", "zone", "down"]


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    d = tmp_path_factory.mktemp("nets")
    return {"one": build_network(DATA / "short.nod.xml", DATA / "short.edg.xml", d / "one.net.xml"),
            "two": build_network(DATA / "short.nod.xml", DATA / "twolane.edg.xml", d / "two.net.xml")}


def start(backend, net: Path, routes: Path, *extra):
    backend.start([sumo_binary("sumo"), "-n", str(net), "-r", str(routes), "--step-length", "0.1",
                   "--no-step-log", "true", "--collision.action", "warn", *extra])
    backend.simulationStep()


def test_write_platoon_routes_places_the_platoon_on_its_target_curve(nets, tmp_path):
    routes = tmp_path / "p.rou.xml"
    ids = write_platoon_routes(routes, nets["one"], ROUTE, 4, 1.0, 800.0, id="p")
    assert ids == ["p.1", "p.2", "p.3", "p.4"]
    text = routes.read_text()
    assert text.count('insertionChecks="none"') == 4 and text.count('departLane="0"') == 4
    assert text.count('departSpeed="20.000000000"') == 4       # on the target curve: v_d = 20 m/s there
    assert 'departPos="800.000000000"' in text and 'departPos="740.000000000"' in text   # T*v = 20 m apart
    with pytest.raises(ValueError, match=r"rear is 7685.0 m before the start of the route"):
        write_platoon_routes(routes, nets["one"], ROUTE, 400, 1.0, 300.0)
    with pytest.raises(ValueError, match="unknown key"):
        write_platoon_routes(routes, nets["one"], ROUTE, 4, 1.0, 300.0, colour="red")


@pytest.mark.parametrize("backend_name, listener", [("libsumo", False),
                                                    pytest.param("traci", False, marks=pytest.mark.slow),
                                                    pytest.param("traci", True, marks=pytest.mark.slow)])
def test_stepping_by_hand_through_the_arrival_of_every_member(nets, tmp_path, backend_name, listener):
    """The leader reaches its route's end first: step() drops it and the next member leads; no exception."""
    backend = pytest.importorskip(backend_name)
    routes = tmp_path / "p.rou.xml"
    ids = write_platoon_routes(routes, nets["one"], ROUTE, 4, 1.0, 3420.0, id="p")
    start(backend, nets["one"], routes)
    lost = []
    try:
        platoon = attach_platoon(backend, ids, 1.0, on_lost=lambda v, t: lost.extend(v))
        leaders = set()
        if listener:
            platoon.step()
            backend.addStepListener(platoon.listener())
        while backend.simulation.getMinExpectedNumber() > 0:
            if not listener:
                platoon.step()
            if platoon.last_state is not None:
                leaders.add(str(platoon.last_state.ids[0]))
            backend.simulationStep()
        assert (platoon.step() if not listener else platoon.last_state) is None    # everybody arrived
    finally:
        backend.close()
    assert lost == [] and platoon.lost == []
    assert leaders == set(ids)              # each member led once the ones ahead had arrived
    assert len(platoon.members) == 0


def test_stepping_sumo_twice_between_steps_still_sees_arrivals(nets, tmp_path):
    import libsumo

    routes = tmp_path / "p.rou.xml"
    ids = write_platoon_routes(routes, nets["one"], ROUTE, 3, 1.0, 3460.0, id="p")
    start(libsumo, nets["one"], routes)
    try:
        platoon = attach_platoon(libsumo, ids, 1.0)
        while libsumo.simulation.getMinExpectedNumber() > 0:
            platoon.step()
            libsumo.simulationStep()
            libsumo.simulationStep()       # a script that steps SUMO twice: the first arrival is not listed now
        assert platoon.step() is None
    finally:
        libsumo.close()
    assert platoon.lost == []


def test_a_member_removed_from_outside_is_lost_and_the_one_behind_follows_on(nets, tmp_path):
    import libsumo

    routes = tmp_path / "p.rou.xml"
    ids = write_platoon_routes(routes, nets["one"], ROUTE, 4, 1.0, 800.0, id="p")
    start(libsumo, nets["one"], routes)
    lost = []
    try:
        platoon = attach_platoon(libsumo, ids, 1.0, on_lost=lambda v, t: lost.append((t, v)))
        for k in range(50):
            platoon.step()
            if k == 20:
                libsumo.vehicle.remove("p.2")
            libsumo.simulationStep()
        state = platoon.step()
    finally:
        libsumo.close()
    assert [v for _, v in lost] == [["p.2"]]
    assert state.ids.tolist() == ["p.1", "p.3", "p.4"]


def test_members_on_different_lanes_are_refused_or_put_on_one(nets, tmp_path):
    import libsumo

    routes = tmp_path / "mixed.rou.xml"
    ids = write_platoon_routes(routes, nets["two"], ROUTE, 3, 1.0, 800.0, id="p")
    # p.2 inserted on the other lane, as a route file without departLane may do
    routes.write_text(re.sub(r'(id="p\.2"[^>]*)departLane="0"', r'\1departLane="1"', routes.read_text()))
    start(libsumo, nets["two"], routes)
    try:
        lanes = [libsumo.vehicle.getLaneIndex(i) for i in ids]
        assert lanes == [0, 1, 0]
        with pytest.raises(SumoError, match=r"platoon members on different lanes: 'p.2' on up_1 \(not up_0\)"):
            attach_platoon(libsumo, ids, 1.0)
        platoon = attach_platoon(libsumo, ids, 1.0, lane=0)
        assert [libsumo.vehicle.getLaneIndex(i) for i in ids] == [0, 0, 0]
        for _ in range(100):
            platoon.step()
            libsumo.simulationStep()
        headway = platoon.step().headway[1:]
    finally:
        libsumo.close()
    assert abs(headway - 1.0).max() < 0.01     # on one lane, each member follows the one ahead: T again


def test_a_users_script_steps_exactly_what_sumo_platoon_run_steps(tmp_path):
    """The same network and route file, stepped by sumo-platoon run and by attach_platoon in a script: the
    same trajectories, bit for bit (both step the one fleet)."""
    import json

    import libsumo

    from conftest import SHORT
    from sumo_platoon.cli import main
    from sumo_platoon.io.trajectories import read_trajectories

    run = tmp_path / "run"
    perturbed = ["--set", "platoon.perturbations=[{vehicle = 3, dx = 5.0}]", "--set", "simulation.end=40.0"]
    assert main(["run", str(SHORT), "--out", str(run), "--no-progress", *perturbed]) == 0
    sc = json.loads((run / "scenario.json").read_text())
    libsumo.start([sumo_binary("sumo"), "-n", str(run / "network.net.xml"), "-r", str(run / "platoon.rou.xml"),
                   "--step-length", "0.1", "--no-step-log", "true", "--collision.action", "warn",
                   "--collision.mingap-factor", "0"])
    try:
        libsumo.simulationStep()                  # SUMO inserts the platoon
        ids = [f"{sc['platoon']['id']}.{i + 1}" for i in range(sc["platoon"]["vehicles"])]
        platoon = attach_platoon(libsumo, ids, sc["platoon"]["time_headway"], ramp_length=sc["profile"]["ramp_length"])
        rows = []
        while libsumo.simulation.getTime() < sc["simulation"]["end"] - 0.05 and (st := platoon.step()) is not None:
            rows += [(st.time, v, x, s, a) for v, x, s, a in zip(st.ids, st.x, st.speed, st.feedback.accel)]
            libsumo.simulationStep()
    finally:
        libsumo.close()
    theirs = read_trajectories(run, ["time", "vehicle", "x", "speed", "accel"])
    assert len(rows) == len(theirs)
    mine = list(zip(theirs["time"], theirs["vehicle"], theirs["x"], theirs["speed"], theirs["accel"]))
    assert rows == mine


def test_vehicles_join_and_leave_a_platoon_at_any_step(nets, tmp_path):
    """A vehicle of SUMO's own taken over at the tail follows at T; a member released drives by SUMO again."""
    import libsumo

    ids = _platoon_and_a_late_car(libsumo, nets, tmp_path)
    try:
        assert "late" in libsumo.vehicle.getIDList()
        platoon = attach_platoon(libsumo, ids, 1.0)
        for k in range(400):
            if k == 50:
                platoon.join("late")
            if k == 300:
                platoon.release(["p.2"])
            state = platoon.step()
            if k == 299:
                joined = state
            libsumo.simulationStep()
        released_mode = libsumo.vehicle.getSpeedMode("p.2")
    finally:
        libsumo.close()
    assert joined.ids.tolist() == ["p.1", "p.2", "p.3", "late"]
    assert abs(joined.headway[3] - 1.0) < 0.01          # the newcomer closed up to T behind p.3
    assert state.ids.tolist() == ["p.1", "p.3", "late"] and released_mode == 31
    assert platoon.lost == []


def test_a_refused_join_leaves_the_platoon_as_it_was(nets, tmp_path):
    """An actuator with a lag keeps state per member: the join is refused, and the platoon still steps."""
    import libsumo

    from dataclasses import replace

    from sumo_platoon.control.options import ControlOptions

    ids = _platoon_and_a_late_car(libsumo, nets, tmp_path)
    try:
        platoon = attach_platoon(libsumo, ids, 1.0, options=replace(ControlOptions.paper(3), lag=0.5))
        platoon.step()
        libsumo.simulationStep()
        with pytest.raises(ValueError, match="cannot join"):
            platoon.join("late")
        state = platoon.step()
        libsumo.simulationStep()
        platoon.release(["p.2"])                        # a member leaves after the refused join
        after = platoon.step()
    finally:
        libsumo.close()
    assert state.ids.tolist() == ids and len(state.x) == len(state.speed) == 3
    assert after.ids.tolist() == ["p.1", "p.3"]


def _platoon_and_a_late_car(libsumo, nets, tmp_path):
    """SUMO started with a platoon of 3 (ids returned) and "late", a car of SUMO's own default type 18 m behind
    its last member (T*v = 20 m)."""
    routes = tmp_path / "p.rou.xml"
    ids = write_platoon_routes(routes, nets["one"], ROUTE, 3, 1.0, 800.0, id="p")
    text = routes.read_text().replace("</routes>", '    <vehicle id="late" depart="0" departPos="742" departSpeed="20" '
                                      'departLane="0" insertionChecks="none"><route edges="up zone down"/></vehicle>\n</routes>')
    routes.write_text(text)
    start(libsumo, nets["one"], routes)
    return ids

"""The capacity study's file: its mistakes (one line, exit 2, nothing written), its warning, and the lane-drop
roads of init (the study's real SUMO runs: test_capacity_runs.py)."""
from __future__ import annotations

import pytest

from capacity_study import write_study
from sumo_platoon.cli import main
from sumo_platoon.experiments.capacity import plan_study
from sumo_platoon.scenario.lane_drop import LaneDropRoad, lane_drop_files
from sumo_platoon.scenario.study import load_study


def _one_error(capsys, *words) -> str:
    err = [line for line in capsys.readouterr().err.strip().splitlines() if line]
    assert len(err) == 1 and err[0].startswith("error: "), err
    for w in words:
        assert w in err[0], err[0]
    return err[0]


@pytest.mark.parametrize("change, words", [
    ({"controllers": '["human", "cac"]'}, ["[study].controllers[1]", "unknown controller 'cac'", "cacc"]),
    ({"shares": "[0.0, 1.5]"}, ["[study].shares", "between 0 and 1", "1.5"]),
    ({"seeds": 1}, ["[study].seeds", ">= 2"]),
    ({"controllers": '["paper"]', "extra": "[paper]\ntime_headway = -1.0\n"}, ["[paper].time_headway"]),
    ({"controllers": '["paper"]', "extra": "[paper]\nheadway = 1.0\n"}, ["[paper].headway", "unknown"]),
    ({"controllers": '["paper"]', "extra": "[paper]\nshare = 0.3\n"}, ["[paper].share", "set by the study"]),
    ({"controllers": '["paper"]', "extra": "[paper.controller]\nspeed_law = \"fast\"\n"},
     ["[paper.controller].speed_law"]),
    ({"controllers": '["mylaws.strict:law"]'}, ["[study].controllers[0]", "cannot import 'mylaws.strict:law'",
                                                "looked on Python's path"]),
    ({"controllers": '["laws_for_tests:two_arguments"]'},
     ["[study].controllers[0]", "does not take the arguments of switched_feedback"]),
    ({"controllers": '["sumo_platoon.control.laws:linear_acc"]', "extra": "[paper.controller]\nspacing_law = \"tanh\"\n"},
     ["[paper.controller].spacing_law", "is a setting of the paper's law"]),
])
def test_a_mistake_in_the_study_is_one_line_before_anything_runs(tmp_path, capsys, change, words):
    path = write_study(tmp_path / "road", **change)
    assert main(["capacity", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_error(capsys, str(path), *words)
    assert line.count(str(path)) == 1
    assert not (tmp_path / "out").exists()


def test_a_road_without_a_lane_drop_or_room_for_the_detectors_is_refused(tmp_path, capsys):
    flat = write_study(tmp_path / "flat", road=LaneDropRoad(2, 1, approach_length=800.0))
    edges = flat.parent / "road.edg.xml"
    edges.write_text(edges.read_text().replace('numLanes="1"', 'numLanes="2"'))
    assert main(["capacity", str(flat), "--out", str(tmp_path / "out")]) == 2
    _one_error(capsys, "[base]", "cannot find the closure", "no edge of the network")
    named = write_study(tmp_path / "named", extra='')
    named.write_text(named.read_text().replace('edges = "road.edg.xml"', 'edges = "road.edg.xml"\nclosure = "exit"'))
    assert main(["capacity", str(named), "--out", str(tmp_path / "out")]) == 2
    _one_error(capsys, "[base].closure", "'exit'", "not a lane drop")
    short = write_study(tmp_path / "short", road=LaneDropRoad(2, 1, 2, zone_length=12.0))
    assert main(["capacity", str(short), "--out", str(tmp_path / "out")]) == 2
    _one_error(capsys, "[base]", "'zone'", "too short for the loops")
    assert not (tmp_path / "out").exists()


def test_a_demand_that_never_exceeds_the_closure_is_a_warning(tmp_path, capsys):
    path = write_study(tmp_path / "road")
    path.write_text(path.read_text().replace("flows = [1200.0, 3200.0, 3200.0]", "flows = [600.0, 1300.0, 1300.0]"))
    warnings = plan_study(load_study(path)).warnings
    assert len(warnings) == 1 and "[demand].flows" in warnings[0] and "1300 veh/h" in warnings[0]
    (tmp_path / "taken").write_text("a file")
    assert main(["capacity", str(path), "--out", str(tmp_path / "taken")]) == 2   # the warning comes first
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("warning: ") and "HCM 2010: 1400 veh/h/lane" in err[0] and err[1].startswith("error: ")
    path.write_text(path.read_text().replace("flows = [600.0, 1300.0, 1300.0]", "flows = [600.0, 1500.0, 1300.0]"))
    assert plan_study(load_study(path)).warnings == ()


@pytest.mark.parametrize("drop, lanes", [("2:1", (2, 1)), ("3:2", (3, 2))])
def test_init_writes_a_lane_drop_whose_closure_is_found(tmp_path, drop, lanes):
    assert main(["init", str(tmp_path / "road"), "--lane-drop", drop]) == 0
    plan = plan_study(load_study(tmp_path / "road" / "study.toml"))
    c = plan.closure
    assert (c.closure, c.lanes_before, c.lanes_in) == ("zone", *lanes)
    assert c.route == ("approach", "taper", "zone", "exit")
    assert len(c.loops) == lanes[1] and len(c.areas) == lanes[0]
    # the loops stand 900 m into the zone; each queue detector covers the 2.25 km before the zone, to its lane's end
    assert {pos for _, _, pos in c.loops} == {900.0}
    assert all(2240.0 < length <= 2250.0 for *_, length in c.areas)   # less the junctions' shapes
    assert all(lanes_[-1].startswith("taper_") for _, lanes_, *_ in c.areas)


def test_init_refuses_a_road_that_is_no_lane_drop(tmp_path, capsys):
    assert main(["init", str(tmp_path / "road"), "--lane-drop", "1:2"]) == 2
    _one_error(capsys, "init:", "fewer lanes")
    assert main(["init", str(tmp_path / "road"), "--lane-drop", "2:1", "--limits", "30", "20"]) == 2
    _one_error(capsys, "three sections")
    with pytest.raises(ValueError, match="taper"):
        lane_drop_files(LaneDropRoad(taper_length=-1.0))


def test_calibration_points_are_sumo_defaults_then_every_grid_combination(tmp_path):
    from sumo_platoon.experiments.calibrate import best_point, calibration_frame, grid_points, human_table

    path = write_study(tmp_path / "road", extra="\n[calibrate]\ntarget = 1400.0\n\n[calibrate.grid]\n"
                                                "tau = [1.0, 1.5]\nactionStepLength = [0.5]\n")
    study = load_study(path)
    points = grid_points(study)
    # SUMO's defaults first; then [human] (actionStepLength 1.0) overridden by each combination of the grid
    assert points == [{}, {"actionStepLength": 0.5, "tau": 1.0}, {"actionStepLength": 0.5, "tau": 1.5}]

    def rec(point, seed, q):
        return {"point": point, "seed": seed, "status": "completed", "measures": {"discharge_vphpl": q}}

    records = [rec(0, 1, 2400.0), rec(0, 2, 2500.0), rec(1, 1, 1500.0), rec(1, 2, 1600.0), rec(2, 1, 1300.0),
               rec(2, 2, 1420.0), {"point": 2, "seed": 3, "status": "failed", "measures": {}}]
    frame = calibration_frame(records, points, study)
    assert list(frame["discharge_vphpl"]) == [2450.0, 1550.0, 1360.0] and list(frame["seeds"]) == [2, 2, 2]
    # in 1,072-1,500: only the last point; it is 40 veh/h/lane from the target
    assert list(frame["in_band"]) == [False, False, True] and frame["distance_vphpl"][2] == pytest.approx(40.0)
    best = best_point(frame)
    assert int(best["point"]) == 2
    assert human_table(best, ["actionStepLength", "tau"]) == "[human]\nactionStepLength = 0.5\ntau = 1.5"
    assert best_point(frame[frame["point"] < 2]) is None


def test_a_sumocfg_base_lends_its_network_and_additional_files(tmp_path):
    from sumo_platoon.experiments.capacity import case_specs
    from sumo_platoon.sumo.prepare.network import build_network

    road = write_study(tmp_path / "road")
    (tmp_path / "cfg").mkdir()
    net = build_network(road.parent / "road.nod.xml", road.parent / "road.edg.xml", tmp_path / "cfg" / "my.net.xml")
    (tmp_path / "cfg" / "signs.add.xml").write_text('<additional>\n  <variableSpeedSign id="vss" lanes="zone_0">\n'
                                                    '    <step time="0" speed="20"/>\n  </variableSpeedSign>\n'
                                                    '</additional>\n')
    (tmp_path / "cfg" / "my.sumocfg").write_text(
        '<configuration><input><net-file value="my.net.xml"/><route-files value="gone.rou.xml"/>'
        '<additional-files value="signs.add.xml"/></input></configuration>\n')
    study = road.read_text().replace('nodes = "road.nod.xml"\nedges = "road.edg.xml"',
                                     'sumocfg = "../cfg/my.sumocfg"')
    (road.parent / "cfg_study.toml").write_text(study)
    plan = plan_study(load_study(road.parent / "cfg_study.toml"))
    assert plan.closure.closure == "zone" and plan.net_xml == net.read_bytes()
    spec = case_specs(plan, tmp_path / "out")[0]
    # the config's additional file goes with every case, its routes do not: the study's demand replaces them
    assert spec["copy"]["base_0.add.xml"] == str(tmp_path / "cfg" / "signs.add.xml")
    assert '<additional-files value="detectors.add.xml,base_0.add.xml"/>' in spec["files"]["case.sumocfg"]
    assert "gone.rou.xml" not in spec["files"]["case.sumocfg"]


def test_calibration_prefers_a_point_whose_whole_interval_lies_in_the_band(tmp_path):
    from sumo_platoon.experiments.calibrate import best_point, calibration_frame

    study = load_study(write_study(tmp_path / "road"))
    points = [{}, {"tau": 1.2}, {"tau": 1.4}]
    records = [{"point": j, "seed": k, "status": "completed", "measures": {"discharge_vphpl": q}}
               for j, values in ((0, (2400, 2450, 2500)), (1, (1440, 1450, 1460)), (2, (1000, 1400, 1800)))
               for k, q in enumerate(values)]
    frame = calibration_frame(records, points, study)
    # point 2's mean is the target itself, but its interval (t(0.975, 2) = 4.30 times 400/sqrt(3)) is
    # 1400 +- 994; point 1's is 1450 +- 24.8, inside 1,072-1,500: point 1
    assert list(frame["interval_in_band"]) == [False, True, False] and list(frame["in_band"]) == [False, True, True]
    assert int(best_point(frame)["point"]) == 1

"""SUMO's detectors on the short work zone: placement, parsing, and the steady-state check."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from conftest import dump_toml, scenario_dict
from sumo_platoon.cli import main
from sumo_platoon.sumo.route.network import Network, route_geometry
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run import run_scenario
from sumo_platoon.analysis.passage import linear_ramp_headway
from sumo_platoon.io.trajectories import read_trajectories

#: Long enough for all 10 vehicles to pass the loops upstream, on the ramp and in the zone.
END_S = 150.0


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The short work zone with the default detectors, run once for the module."""
    root = tmp_path_factory.mktemp("detectors")
    data = scenario_dict()
    data["simulation"]["end"] = END_S
    path = root / "short.toml"
    path.write_text(dump_toml(data), encoding="utf-8")
    out = root / "run"
    summary = run_scenario(load_scenario(path), out, progress=False)
    return out, summary


def _additional(run_dir):
    return {el.get("id"): el for el in ET.parse(run_dir / "detectors.add.xml").getroot()}


def test_user_detectors_are_written_where_asked(write_scenario, tmp_path):
    sc = write_scenario({"simulation": {"end": 5.0}, "detectors": {"list": [
        {"id": "loop_up", "position": 600.0},
        {"id": "area_zone", "position": 2000.0, "kind": "E2", "length": 40.0, "period": 2.0},
    ]}})
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--no-progress"]) == 0
    dets = _additional(out)
    geo = route_geometry(Network.read(out / "network.net.xml"), ["up", "zone", "down"], 0)
    assert dets["loop_up"].tag == "inductionLoop"
    assert dets["loop_up"].get("lane") == "up_0"
    assert float(dets["loop_up"].get("pos")) == pytest.approx(600.0)
    area = dets["area_zone"]
    assert area.tag == "laneAreaDetector" and area.get("lane") == "zone_0"
    # the zone edge starts after the junction lane: lane positions are route positions minus its start
    assert float(area.get("pos")) == pytest.approx(2000.0 - geo.start[1], abs=1e-4)
    assert geo.start[1] > geo.end[0]
    assert float(area.get("endPos")) - float(area.get("pos")) == pytest.approx(40.0, abs=1e-4)
    assert float(area.get("period")) == 2.0
    # the instant loops that time the platoon
    assert {"loop_up.i", "area_zone.begin", "area_zone.end"} <= set(dets)
    table = pd.read_csv(out / "detectors.csv")
    assert {"detector", "kind", "x", "begin", "end", "vehicles", "flow", "density", "speed",
            "occupancy"} <= set(table.columns)
    assert set(table["detector"]) == {"loop_up", "area_zone"}


@pytest.mark.parametrize("entry, key, words", [
    ({"position": 3600.0}, "[detectors].list[0].position", "0 .. 3500"),
    ({"position": 1480.0, "kind": "E2", "length": 50.0}, "[detectors].list[0].length", "one edge"),
    ({"position": 10.0, "kind": "E3"}, "[detectors].list[0].kind", '"E1", "E2"'),
])
def test_a_detector_off_the_route_is_a_clear_error(write_scenario, tmp_path, capsys, entry, key, words):
    sc = write_scenario({"detectors": {"list": [entry]}})
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert str(sc) in err[0] and key in err[0] and words in err[0]
    assert "Traceback" not in err[0]
    assert not (out / "summary.json").exists()


def test_loop_counts_equal_platoon_vehicles_crossing_in_the_trajectories(default_run):
    out, _ = default_run
    traj = read_trajectories(out)
    span = traj.groupby("vehicle")["x"].agg(["min", "max"])
    intervals = pd.read_csv(out / "detectors.csv")
    passages = pd.read_csv(out / "passages.csv")
    layout = json.loads((out / "detectors.json").read_text())
    loops = [d for d in layout["detectors"] if d["kind"] == "E1"]
    # the route ends inside the ramp up: no downstream stretch, so no loop there
    assert [d["label"] for d in loops] == ["upstream", "ramp_down", "zone", "ramp_up"]
    seen_some = 0
    for d in loops:
        crossing = int(((span["min"] < d["x"]) & (span["max"] >= d["x"])).sum())
        counted = int(intervals.loc[intervals["detector"] == d["id"], "vehicles"].sum())
        timed = int((passages["detector"] == d["id"] + ".i").sum())
        assert counted == crossing, d["id"]
        assert timed == crossing, d["id"]
        seen_some += crossing > 0
    assert seen_some >= 3  # upstream, ramp and zone loops see the whole platoon


def test_validation_reproduces_the_flow_1_over_T(default_run):
    out, summary = default_run
    table = pd.read_csv(out / "validation.csv").set_index("detector")
    T = 1.0
    for det in ("e1_upstream", "e1_zone"):
        assert table.at[det, "samples"] == 10
        assert abs(table.at[det, "flow"] / (3600.0 / T) - 1.0) <= 0.01, det
    # k = 1/(T v_d): 50 veh/km at 20 m/s, 100 veh/km at 10 m/s, within 2%
    assert table.at["e2_upstream", "density"] == pytest.approx(50.0, rel=0.02)
    assert table.at["e2_zone", "density"] == pytest.approx(100.0, rel=0.02)
    # Wardrop: the area detector's k*v is the loop's flow
    assert abs(table.at["e2_zone", "wardrop_err"]) <= 0.01
    # on the ramp (M T = 0.02 here) 10 vehicles pass at about the target curve's headway, 1 % off 1/T
    q_ramp = 3600.0 / linear_ramp_headway(10.0 / 500.0, T)
    assert table.at["e1_ramp_down", "flow_target"] == pytest.approx(q_ramp, rel=1e-9)
    assert abs(table.at["e1_ramp_down", "flow_target_err"]) <= 0.002
    assert table.at["e1_ramp_down", "verdict"] == "holds"
    v = summary["validation"]
    assert v["max_flow_rel_error"] == pytest.approx(table.loc[table["kind"] == "E1", "flow_err"].abs().max())
    assert v["max_density_rel_error"] <= 0.02
    written = json.loads((out / "summary.json").read_text())
    assert written["validation"]["max_flow_rel_error"] == pytest.approx(v["max_flow_rel_error"])
    assert written["validation"]["failed"] == v["failed"]


def test_validate_command_redoes_the_check(default_run, capsys):
    out, _ = default_run
    (out / "validation.csv").unlink()
    rc = main(["validate", str(out)])
    text = capsys.readouterr().out
    assert (out / "validation.csv").exists()
    table = pd.read_csv(out / "validation.csv")
    assert rc == 0 and "fails" not in set(table["verdict"])
    assert main(["validate", str(out), "--strict"]) == 0
    for det in table["detector"]:
        assert det in text
    assert "e1_zone" in text and "3600" in text


def test_validate_command_on_a_folder_without_detectors(tmp_path, capsys):
    assert main(["validate", str(tmp_path)]) == 2
    assert f"{tmp_path}: is an empty folder, not a run folder" in capsys.readouterr().err
    for name, text in (("summary.json", '{"status": "completed"}'), ("scenario.json", "{}"), ("profile.csv", "x\n")):
        (tmp_path / name).write_text(text)
    assert main(["validate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path}: has no detectors.json; the run had no detectors" in err


def test_detectors_can_be_turned_off(write_scenario, tmp_path):
    sc = write_scenario({"simulation": {"end": 2.0}, "detectors": {"enabled": False}})
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--no-progress"]) == 0
    assert not (out / "detectors.add.xml").exists()
    assert "validation" not in json.loads((out / "summary.json").read_text())


def test_default_e2_lies_on_one_edge_inside_its_stretch(default_run):
    out, _ = default_run
    dets = _additional(out)
    layout = {d["id"]: d for d in json.loads((out / "detectors.json").read_text())["detectors"]}
    for d in layout.values():
        if d["kind"] == "E2":
            el = dets[d["id"]]
            assert float(el.get("endPos")) - float(el.get("pos")) == pytest.approx(d["x_end"] - d["x"], abs=1e-3)
            # a whole number of steady spacings (T*v_d = 20 m or 10 m here): 3 for 10 vehicles
            spacing = 20.0 if d["label"] != "zone" else 10.0
            assert (d["x_end"] - d["x"]) / spacing == pytest.approx(3.0)
    np.testing.assert_array_less(0, [float(dets[i].get("pos")) for i in layout])


def test_outputs_cut_short_still_validate(default_run, tmp_path):
    """A run that fails mid-way leaves unterminated XML: what is complete is used, nothing crashes."""
    import shutil

    from sumo_platoon.sumo.readouts.detectors import validate_run

    out, _ = default_run
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    for name in ("e1.xml", "e1_instant.xml", "e2.xml"):
        text = (cut / name).read_text()
        (cut / name).write_text(text[: len(text) // 2])
    table, entries = validate_run(cut)
    assert len(table) == len(pd.read_csv(out / "validation.csv"))
    assert entries["detectors"] == len(table)
    # the upstream loop's passages all lie in the first half of the file: its flow is still measured
    assert table.to_frame().set_index("detector").at["e1_upstream", "flow"] == pytest.approx(3600.0, rel=0.01)

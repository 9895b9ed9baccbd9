"""A scenario on a SUMO configuration (.sumocfg), SUMO options of its own, SUMO's own fcd-output."""
from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote

import pytest

from conftest import DATA, dump_toml
from sumo_platoon.cli import main
from sumo_platoon.scenario import ScenarioError, load_scenario
from sumo_platoon.scenario.sumocfg import parse_sumo_time, read_sumocfg
from sumo_platoon.sumo.prepare.network import build_network, sumo_binary
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]

CONFIG = """<configuration>
    <input>
        <net-file value="sub dir/short.net.xml"/>
        <route-files value="routes/background.rou.xml"/>
        <additional-files value="../extra/own.add.xml"/>
    </input>
    <output>
        <summary-output value="summary.xml"/>
    </output>
    <time>
        <begin value="0"/>
        <end value="0:1:0"/>
        <step-length value="0.2"/>
    </time>
    <processing>
        <time-to-teleport value="100"/>
        <max-depart-delay value="30"/>
    </processing>
    <random_number>
        <seed value="9"/>
    </random_number>
</configuration>
"""

BACKGROUND = """<routes>
    <vType id="bg" length="4.5" sigma="0"/>
    <flow id="bg" type="bg" begin="0" end="60" period="4" departPos="0" departSpeed="max">
        <route edges="up zone down"/>
    </flow>
</routes>
"""

SCENARIO = {
    "network": {"sumocfg": "../cfg/run.sumocfg"},
    "route": {"edges": ["up", "zone", "down"]},
    "platoon": {"vehicles": 5, "time_headway": 1.0, "leader_position": 900.0},
    "detectors": {"enabled": False},
}


@pytest.fixture(scope="module")
def config_dir(tmp_path_factory):
    """A config in cfg/ with its net in a folder with a space, its traffic in routes/, an additional one level up."""
    root = tmp_path_factory.mktemp("sumocfg")
    cfg = root / "cfg"
    (cfg / "sub dir").mkdir(parents=True)
    (cfg / "routes").mkdir()
    (root / "extra").mkdir()
    build_network(DATA / "short.nod.xml", DATA / "short.edg.xml", cfg / "sub dir" / "short.net.xml")
    (cfg / "routes" / "background.rou.xml").write_text(BACKGROUND)
    (root / "extra" / "own.add.xml").write_text("<additional/>\n")
    (cfg / "run.sumocfg").write_text(CONFIG)
    (root / "scen").mkdir()
    return root


def scenario_file(root: Path, changes: dict | None = None, name: str = "s.toml") -> Path:
    data = json.loads(json.dumps(SCENARIO))
    for table, keys in (changes or {}).items():
        data.setdefault(table, {}).update(keys)
    path = root / "scen" / name
    path.write_text(dump_toml(data))
    return path


def saved_by_sumo(config: Path, out: Path) -> dict:
    """The options SUMO itself resolved from a config (``--save-configuration`` writes absolute paths)."""
    proc = subprocess.run([sumo_binary("sumo"), "-c", str(config), "--save-configuration", str(out)],
                          capture_output=True)
    if proc.returncode:   # an option this build lacks (osg-view of the 3D games)
        return None
    return {el.tag: el.get("value") for section in ET.parse(out).getroot() for el in section}


def files(value: str) -> list[str]:
    """A saved file list as paths (SUMO writes them %-encoded and without normalizing '..')."""
    return [str(Path(unquote(f)).resolve()) for f in value.split(",")]


def test_config_paths_resolve_as_sumo_resolves_them(config_dir, tmp_path):
    ours = read_sumocfg(config_dir / "cfg" / "run.sumocfg")
    sumo = saved_by_sumo(config_dir / "cfg" / "run.sumocfg", tmp_path / "saved.sumocfg")
    for option in ("net-file", "route-files", "additional-files", "summary-output"):
        assert list(ours.files(option)) == files(sumo[option]), option


@pytest.mark.slow
def test_configs_shipped_with_sumo_resolve_as_sumo_resolves_them(tmp_path):
    import sumo

    configs = sorted((Path(sumo.SUMO_HOME) / "tools" / "game").glob("*.sumocfg"))
    checked = 0
    for config in configs:
        ours = read_sumocfg(config)
        saved = saved_by_sumo(config, tmp_path / f"{config.stem}.sumocfg")
        if saved is None:
            continue
        checked += 1
        for option in ("net-file", "route-files", "additional-files", "gui-settings-file"):
            if option in ours.options:
                assert list(ours.files(option)) == files(saved[option]), (config.name, option)
        assert ours.time("end") == parse_sumo_time(saved["end"]), config.name
    assert checked >= 12


def test_sumo_times():
    assert parse_sumo_time("300") == 300.0
    assert parse_sumo_time(".2") == 0.2
    assert parse_sumo_time("15:0:0") == 54000.0          # h:m:s, as fokr_bs_demo.sumocfg writes its begin
    assert parse_sumo_time("1:0:1:30") == 86400 + 90.0   # d:h:m:s


def test_the_config_fills_what_the_scenario_does_not_set(config_dir):
    sc = load_scenario(scenario_file(config_dir))
    cfg = config_dir / "cfg"
    assert sc.network.net == str(cfg / "sub dir" / "short.net.xml")
    assert sc.traffic.routes == (str(cfg / "routes" / "background.rou.xml"),)
    assert sc.traffic.additional == (str(config_dir / "extra" / "own.add.xml"),)
    assert (sc.simulation.begin, sc.simulation.end, sc.simulation.step_length, sc.simulation.seed) == \
        (0.0, 60.0, 0.2, 9)
    # the scenario's own keys win; its own paths are relative to the scenario file
    sc = load_scenario(scenario_file(config_dir, {"simulation": {"step_length": 0.1, "end": 30.0},
                                                  "traffic": {"routes": []}}, "own.toml"))
    assert (sc.simulation.step_length, sc.simulation.end, sc.traffic.routes) == (0.1, 30.0, ())


def test_a_config_that_cannot_be_read_is_one_line(config_dir, capsys):
    bad = config_dir / "scen" / "bad.sumocfg"
    bad.write_text("<configuration><input>")
    path = scenario_file(config_dir, {"network": {"sumocfg": "bad.sumocfg"}}, "bad.toml")
    assert main(["run", str(path), "--out", str(config_dir / "never")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[network].sumocfg" in err[0] and "bad.sumocfg" in err[0]


def test_a_run_on_the_config_has_its_traffic_and_options(config_dir):
    out = config_dir / "run"
    assert main(["run", str(scenario_file(config_dir)), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["collisions"] == 0
    assert summary["background_vehicles"] >= 10                 # the config's flow, every 4 s
    assert summary["step_length"] == 0.2 and summary["steps"] == 299   # the config's step and end (60 s)
    cmd = (out / "sumo_command.txt").read_text()
    assert f"-c {config_dir / 'cfg' / 'run.sumocfg'}" in cmd       # everything else comes from the config
    # the config's output goes into the run folder, not beside the config
    assert (out / "summary.xml").is_file() and not (config_dir / "cfg" / "summary.xml").exists()
    # its processing options are SUMO's own: max-depart-delay is not on the command line but applies
    assert "max-depart-delay" not in cmd
    assert "--route-files" in cmd and "background.rou.xml" in cmd and "platoon.rou.xml" in cmd


def test_sumocfg_on_the_command_line(config_dir, tmp_path):
    path = scenario_file(config_dir, {"network": {"sumocfg": "nowhere.sumocfg"}}, "cli.toml")
    out = tmp_path / "run"
    args = ["run", str(path), "--out", str(out), "--no-progress", "--sumocfg", "../cfg/run.sumocfg", "--end", "20"]
    import os

    old = os.getcwd()
    os.chdir(config_dir / "scen")   # --sumocfg is relative to where the command runs
    try:
        assert main(args) == 0
    finally:
        os.chdir(old)
    assert json.loads((out / "summary.json").read_text())["background_vehicles"] >= 3


def test_more_sumo_options_are_passed_and_the_runs_own_are_refused(write_scenario, tmp_path, capsys):
    path = write_scenario({"simulation": {"end": 10.0}, "detectors": {"enabled": False},
                           "sumo": {"options": ["--emission-output", str(tmp_path / "em.xml"), "--threads", "2"]}})
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    assert (tmp_path / "em.xml").is_file()
    assert "--threads 2" in (tmp_path / "run" / "sumo_command.txt").read_text()
    path = write_scenario({"sumo": {"options": ["--end", "5", "--collision.action=teleport", "-r", "x.rou.xml"]}},
                          name="owned.toml")
    assert main(["run", str(path), "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "--end is set by the run (use [simulation] end)" in err[0]
    assert "--collision.action is set by the run" in err[0] and "--route-files is set by the run" in err[0]


def test_fcd_output_of_the_platoon_written_by_sumo(write_scenario, tmp_path):
    path = write_scenario({"simulation": {"end": 5.0}, "output": {"fcd": "platoon"}, "detectors": {"enabled": False}})
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    fcd = [el.attrib for el in ET.parse(out / "fcd.xml").getroot().iter("vehicle")]
    traj = read_trajectories(out)
    assert {v["id"] for v in fcd} == set(traj["vehicle"])
    # SUMO's positions are the trajectories' (x is the route position of the front bumper here: one straight lane)
    first = next(v for v in fcd if v["id"] == "platoon.1")
    assert float(first["x"]) == pytest.approx(traj[traj["vehicle"] == "platoon.1"]["x"].iloc[0], abs=0.01)


def test_begin_from_the_scenario_departs_the_platoon_then(write_scenario, tmp_path):
    path = write_scenario({"simulation": {"begin": 100.0, "end": 110.0}})
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    traj = read_trajectories(out)
    assert traj["time"].min() == pytest.approx(100.1) and traj["time"].max() == pytest.approx(109.9)
    assert 'depart="100.0"' in (out / "platoon.rou.xml").read_text()


def test_a_sumo_path_to_a_config_shipped_with_sumo(tmp_path):
    sc = load_scenario(ROOT / "scenarios" / "a10kw_workzone.toml")
    assert sc.network.sumocfg.endswith("tools/game/A10KW.sumocfg") and Path(sc.network.sumocfg).is_file()
    assert sc.network.net.endswith("A10KW/osm.net.xml")
    assert len(sc.traffic.routes) == 7                        # the config's own traffic
    assert sc.simulation.step_length == 0.1 and sc.simulation.end == 150.0   # the scenario's own


def test_a_scenario_without_any_network_names_the_sumocfg_too(write_scenario):
    with pytest.raises(ScenarioError) as err:
        load_scenario(write_scenario({"network": None}))
    assert "'sumocfg'" in str(err.value)


def test_options_that_would_copy_or_coarsen_the_platoon_are_refused(config_dir, write_scenario, tmp_path, capsys):
    scaled = config_dir / "cfg" / "scaled.sumocfg"
    scaled.write_text(CONFIG.replace("<processing>", '<processing>\n        <scale value="3"/>'))
    path = scenario_file(config_dir, {"network": {"sumocfg": "../cfg/scaled.sumocfg"}}, "scaled.toml")
    assert main(["run", str(path), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "<scale value='3'/>: SUMO's --scale copies every vehicle, the platoon's too" in err[0]
    path = write_scenario({"sumo": {"options": ["--scale", "2", "--mesosim", "true"]}})
    assert main(["run", str(path), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert "--scale is set by the run" in err and "--mesosim is set by the run" in err

"""What other drivers see of an automated vehicle: a lane changer in front of one needs the gap its vType's human
driver would need (SUMO's follower secure gap, from the follower's own tau), unless the scenario asks for a
cooperative merge; and the law still keeps T inside a platoon (SUMO's safe speed, with the human tau, does not
hold a member back)."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sumo_platoon.cli import main
from sumo_platoon.io.trajectories import read_trajectories

from conftest import DATA, dump_toml

#: [s] the automated vType's own tau (SUMO's default is 1 s: another value shows which one SUMO uses)
TAU = 1.3

# A slow car on the left lane keeps right in front of the automated car "a"; "b" follows "a" in its platoon.
ROUTES = f"""<routes>
  <vType id="human" length="4.5" sigma="0" speedDev="0" maxSpeed="17"/>
  <vType id="auto" length="4.5" sigma="0" speedDev="0" tau="{TAU}"/>
  <route id="r" edges="up zone down"/>
  <vehicle id="b" type="auto" route="r" depart="0" departLane="0" departPos="20" departSpeed="17"/>
  <vehicle id="a" type="auto" route="r" depart="0" departLane="0" departPos="60" departSpeed="17"/>
  <vehicle id="slow" type="human" route="r" depart="0" departLane="1" departPos="140" departSpeed="17"/>
</routes>
"""


def run(tmp_path: Path, name: str, integrator: str = "euler", **automation) -> tuple[dict, list[dict], Path]:
    """The run's summary, SUMO's lane changes, and its folder."""
    (tmp_path / "gap.rou.xml").write_text(ROUTES, encoding="utf-8")
    lc = tmp_path / f"{name}.lanechanges.xml"
    scenario = {
        "simulation": {"step_length": 0.1, "end": 40.0, "seed": 1, "integrator": integrator},
        "network": {"nodes": str(DATA / "short.nod.xml"), "edges": str(DATA / "twolane.edg.xml")},
        "route": {"edges": ["up", "zone", "down"]},
        "traffic": {"routes": [str(tmp_path / "gap.rou.xml")]},
        # the automated cars keep their lane (they would overtake the slow car and split their platoon)
        "automation": {"vtypes": ["auto"], "lc_mode": 0, **automation},
        "profile": {"ramp_length": 500.0},
        "detectors": {"enabled": False},
        "sumo": {"options": ["--lanechange-output", str(lc)]},
    }
    path = tmp_path / f"{name}.toml"
    path.write_text(dump_toml(scenario), encoding="utf-8")
    out = tmp_path / name
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    changes = [el.attrib for el in ET.parse(lc).getroot() if el.tag == "change"]
    return json.loads((out / "summary.json").read_text()), changes, out


def change_in_front_of_a(changes: list[dict]) -> dict:
    mine = [c for c in changes if c["id"] == "slow" and c["dir"] == "-1"]
    assert mine, f"the slow car never kept right: {changes}"
    return mine[0]


@pytest.mark.parametrize("integrator", ["euler", "ballistic"])
def test_a_lane_changer_needs_the_gap_the_vtypes_human_driver_would_need(tmp_path, integrator):
    summary, changes, out = run(tmp_path, "default", integrator)
    assert summary["status"] == "completed" and summary["collisions"] == 0
    c = change_in_front_of_a(changes)
    speed, secure = float(c["followerSpeed"]), float(c["followerSecureGap"])
    # SUMO's secure gap of the follower: its speed times its tau, plus the braking difference (>= 0 here: the
    # changer is not faster than the follower); one step's tau would give about 0.1 * speed
    assert float(c["speed"]) <= speed + 1e-6
    assert secure >= TAU * speed - 0.01, c
    assert float(c["followerGap"]) >= secure
    # the law closes up to T behind the member ahead all the same, with SUMO's Euler or ballistic update: SUMO's
    # safe speed with the human tau would hold b back at about TAU plus a car length over its speed
    t = read_trajectories(out)
    b = t[(t["vehicle"] == "b") & t["headway"].notna()]
    assert b["headway"].min() <= 1.0 + 0.01, b["headway"].describe()


def test_a_cooperative_merge_lets_lane_changers_in_with_one_steps_gap(tmp_path):
    _, changes, _ = run(tmp_path, "cooperative", cooperative_merge=True)
    c = change_in_front_of_a(changes)
    speed, secure = float(c["followerSpeed"]), float(c["followerSecureGap"])
    # one step's tau, plus the braking difference to the slower changer (both brake at SUMO's 4.5 m/s^2)
    braking = (speed ** 2 - float(c["speed"]) ** 2) / (2 * 4.5)
    assert secure <= 0.1 * speed + braking + 0.5 < TAU * speed, c


def test_a_cooperative_merge_outside_automation_is_refused(tmp_path, capsys):
    (tmp_path / "gap.rou.xml").write_text(ROUTES, encoding="utf-8")
    path = DATA / "short.toml"
    code = main(["run", str(path), "--out", str(tmp_path / "x"), "--no-progress",
                 "--set", "platoon.cooperative_merge=true"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error:") and "cooperative_merge" in err[0], err


@pytest.mark.parametrize("value", ['"yes"', "1"])
def test_a_cooperative_merge_that_is_no_boolean_is_refused(tmp_path, capsys, value):
    (tmp_path / "gap.rou.xml").write_text(ROUTES, encoding="utf-8")
    scenario = {"simulation": {"end": 1.0}, "network": {"nodes": str(DATA / "short.nod.xml"),
                                                        "edges": str(DATA / "twolane.edg.xml")},
                "route": {"edges": ["up", "zone", "down"]}, "traffic": {"routes": [str(tmp_path / "gap.rou.xml")]},
                "automation": {"vtypes": ["auto"]}}
    path = tmp_path / "bad.toml"
    path.write_text(dump_toml(scenario), encoding="utf-8")
    code = main(["run", str(path), "--out", str(tmp_path / "x"), "--no-progress",
                 "--set", f"automation.cooperative_merge={value}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "[automation].cooperative_merge" in err[0], err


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


def run(tmp_path: Path, name: str, **automation) -> tuple[dict, list[dict], Path]:
    """The run's summary, SUMO's lane changes, and its folder."""
    (tmp_path / "gap.rou.xml").write_text(ROUTES, encoding="utf-8")
    lc = tmp_path / f"{name}.lanechanges.xml"
    scenario = {
        "simulation": {"step_length": 0.1, "end": 40.0, "seed": 1},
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


def test_a_lane_changer_needs_the_gap_the_vtypes_human_driver_would_need(tmp_path):
    summary, changes, out = run(tmp_path, "default")
    assert summary["status"] == "completed" and summary["collisions"] == 0
    c = change_in_front_of_a(changes)
    speed, secure = float(c["followerSpeed"]), float(c["followerSecureGap"])
    # SUMO's secure gap of the follower: its speed times its tau, plus the braking difference (>= 0 here: the
    # changer is not faster than the follower); one step's tau would give about 0.1 * speed
    assert float(c["speed"]) <= speed + 1e-6
    assert secure >= TAU * speed - 0.01, c
    assert float(c["followerGap"]) >= secure
    # the law closes up to T behind the member ahead all the same: SUMO's safe speed with the human tau
    # would hold b back at about TAU plus a car length over its speed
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


#: SUMO's safe speed behind a vehicle (libsumo's getFollowSpeed of a Krauss car with tau = TAU) against
#: krauss_safe_speed over random states: prints the most SUMO's lies below the formula [m/s].
MEASURE = f"""
import sys, numpy as np, libsumo
from sumo_platoon.control.safety import krauss_safe_speed
libsumo.start(["sumo", "-n", sys.argv[1], "-r", sys.argv[2], "--step-length", "0.1", "--no-step-log", "true",
               "--no-warnings", "true"])
libsumo.simulationStep()
rng = np.random.default_rng(7)
below = 0.0
for _ in range(3000):
    v, va, gap = rng.uniform(0, 40), rng.uniform(0, 40), rng.uniform(0, 150)
    da = float(rng.choice([2.0, 4.0, 4.5, 7.5, 9.0]))
    sumo = libsumo.vehicle.getFollowSpeed("a", v, gap, va, da)
    # SUMO's model also bounds it by one step of its acceleration (2.6 m/s^2)
    formula = min(float(krauss_safe_speed(gap, va, 4.5, max(4.5, da), {TAU})), v + 2.6 * 0.1)
    below = max(below, formula - sumo)
libsumo.close()
print(below)
"""


def test_sumos_safe_speed_is_never_far_below_the_formula_the_switch_uses(tmp_path):
    """SUMO's own safe speed behind a vehicle (Krauss, tau 1.3 s) against krauss_safe_speed: never lower by more
    than the switch's margin, so a command the formula lets through is one SUMO lets through."""
    import subprocess
    import sys

    from sumo_platoon.sumo.prepare.network import build_network
    from sumo_platoon.sumo.step.sumo_safe_speed import MARGIN

    net = build_network(DATA / "short.nod.xml", DATA / "twolane.edg.xml", tmp_path / "net.net.xml")
    (tmp_path / "r.rou.xml").write_text(
        f'<routes><vType id="auto" sigma="0" tau="{TAU}"/><vehicle id="a" type="auto" depart="0">'
        '<route edges="up zone down"/></vehicle></routes>', encoding="utf-8")
    out = subprocess.run([sys.executable, "-c", MEASURE, str(net), str(tmp_path / "r.rou.xml")], check=True,
                         capture_output=True, text=True)
    below = float(out.stdout.strip().splitlines()[-1])
    assert 0.0 < below <= MARGIN, below

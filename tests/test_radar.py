"""leader = "radar": a member follows whatever is ahead of it, for instance after a cut-in."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sumo_platoon.sumo.prepare.network import build_network, sumo_binary
from sumo_platoon.sumo.plugin import attach_platoon

DATA = Path(__file__).parent / "data"


def cut_in(tmp_path, leader: str):
    """Five members at 20 m/s, T = 1 s; a car on the next lane cuts in between members 2 and 3 at t = 3 s."""
    import libsumo

    net = build_network(DATA / "short.nod.xml", DATA / "twolane.edg.xml", tmp_path / "two.net.xml")
    cars = "".join(f'<vehicle id="p.{i + 1}" type="p" route="r" depart="0" departLane="0" '
                   f'departPos="{300 - 20 * i}" departSpeed="20" insertionChecks="none"/>' for i in range(5))
    routes = tmp_path / "cutin.rou.xml"
    routes.write_text('<routes><vType id="p" minGap="0" accel="50" decel="50" emergencyDecel="50"/>'
                      '<vType id="car" sigma="0" speedDev="0"/><route id="r" edges="up zone down"/>'
                      f'{cars}<vehicle id="intruder" type="car" route="r" depart="0" departLane="1" '
                      'departPos="270" departSpeed="20" insertionChecks="none"/></routes>')
    libsumo.start([sumo_binary("sumo"), "-n", str(net), "-r", str(routes), "--step-length", "0.1",
                   "--no-step-log", "true", "--collision.action", "warn", "--collision.mingap-factor", "0"])
    collisions, followed, gaps = [], set(), []
    try:
        libsumo.simulationStep()
        platoon = attach_platoon(libsumo, [f"p.{i + 1}" for i in range(5)], 1.0, ramp_length=200.0,
                                 leader=leader, sensor_range=200.0)
        libsumo.vehicle.setLaneChangeMode("intruder", 0)   # an aggressive cut-in: no safety check
        for _ in range(400):
            if abs(libsumo.simulation.getTime() - 3.0) < 1e-6:
                libsumo.vehicle.changeLane("intruder", 0, 60.0)
            state = platoon.step()
            if leader == "radar":
                followed.add(platoon.leader.seen[2])
            libsumo.simulationStep()
            collisions += [(c.collider, c.victim) for c in libsumo.simulation.getCollisions()]
            if libsumo.vehicle.getLaneIndex("intruder") == 0:
                gaps.append(libsumo.vehicle.getLanePosition("intruder") - 5.0
                            - libsumo.vehicle.getLanePosition("p.3"))
        lane = libsumo.vehicle.getLaneIndex("intruder")
    finally:
        libsumo.close()
    return collisions, followed, np.array(gaps), lane, state


def test_cut_in_with_radar_is_handled_without_collision(tmp_path):
    collisions, followed, gaps, lane, state = cut_in(tmp_path, "radar")
    assert lane == 0 and gaps.size > 0                     # the cut-in happened
    assert collisions == []
    assert followed == {"p.2", "intruder"}                 # member 3 saw p.2, then the intruder
    assert gaps.min() > 0
    # member 3 is back at T*v or more behind the intruder (other traffic is followed only inside T*v)
    assert state.headway[2] >= 0.98


def test_same_cut_in_without_radar_collides(tmp_path):
    """The paper's choice (follow the member ahead) does not see the intruder."""
    collisions, *_ = cut_in(tmp_path, "platoon")
    assert ("p.3", "intruder") in collisions

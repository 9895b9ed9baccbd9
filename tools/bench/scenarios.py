"""The bench's scenarios: roads, platoons and traffic written for each measurement."""
from __future__ import annotations

import json
import re
from pathlib import Path


# --- scenarios ------------------------------------------------------------------------------------
def long_platoon(folder: Path, n: int, steps: int, full_log: bool) -> Path:
    """A one-lane road with a 20 -> 10 m/s drop, long enough for n vehicles at T = 1 s on the target curve."""
    leader = 20.0 * n + 100.0
    up = leader + 800.0   # the 500 m ramp starts 300 m ahead of the leader
    (folder / "road.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{up}" y="0"/>'
                                         f'<node id="c" x="{up + 3000}" y="0"/><node id="d" x="{up + 4000}" y="0"/>'
                                         '</nodes>\n')
    (folder / "road.edg.xml").write_text('<edges><edge id="up" from="a" to="b" numLanes="1" speed="20"/>'
                                         '<edge id="zone" from="b" to="c" numLanes="1" speed="10"/>'
                                         '<edge id="down" from="c" to="d" numLanes="1" speed="20"/></edges>\n')
    log = "" if full_log else "vehicles = []\n"
    path = folder / f"platoon{n}_{steps}{'_logged' if full_log else ''}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {(steps + 1) * 0.1:.1f}
[network]
nodes = "road.nod.xml"
edges = "road.edg.xml"
[route]
edges = ["up", "zone", "down"]
[platoon]
vehicles = {n}
time_headway = 1.0
leader_position = {leader}
[profile]
ramp_length = 500.0
[detectors]
enabled = false
[output]
{log}""")
    return path


def many_platoons(folder: Path, steps: int, platoons: int = 100, size: int = 50, lanes: int = 4,
                  background: int = 500) -> Path:
    """``platoons`` platoons of ``size`` on ``lanes`` lanes of a straight road (netconvert builds it), and
    ``background`` vehicles of SUMO's own on one more lane, spread along the road at t = 0."""
    per_lane = -(-platoons // lanes)
    stride = size * 20.0 + 100.0   # a platoon at T = 1 s and 20 m/s, and 100 m to the next one
    length = per_lane * stride + 1000.0
    (folder / "road.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>'
                                         f'<node id="c" x="{length + 2000}" y="0"/></nodes>\n')
    (folder / "road.edg.xml").write_text(f'<edges><edge id="road" from="a" to="b" numLanes="{lanes + 1}" '
                                         f'speed="20"/><edge id="down" from="b" to="c" numLanes="{lanes + 1}" '
                                         'speed="20"/></edges>\n')
    gap = length / (background + 1)
    rows = ['<vType id="bg" length="5" minGap="2.5" speedFactor="1.2" speedDev="0" lcStrategic="-1" '
            'lcSpeedGain="0" lcKeepRight="0" lcCooperative="0"/>', '<route id="bg_route" edges="road down"/>']
    rows += [f'<vehicle id="bg.{k}" type="bg" route="bg_route" depart="0" departLane="{lanes}" '
             f'departPos="{(k + 1) * gap:.1f}" departSpeed="20"/>' for k in range(background)]
    (folder / "background.rou.xml").write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    text = [f"[simulation]\nstep_length = 0.1\nend = {(steps + 1) * 0.1:.1f}\n",
            '[network]\nnodes = "road.nod.xml"\nedges = "road.edg.xml"\n', '[route]\nedges = ["road", "down"]\n',
            '[traffic]\nroutes = ["background.rou.xml"]\n', "[detectors]\nenabled = false\n",
            "[output]\nvehicles = []\n"]
    for j in range(platoons):
        text.append(f'[[platoons]]\nid = "p{j}"\nvehicles = {size}\ntime_headway = 1.0\n'
                    f'leader_position = {length - 500.0 - (j // lanes) * stride:.1f}\nlane = {j % lanes}\n')
    path = folder / f"many_{steps}.toml"
    path.write_text("\n".join(text))
    return path


def sliding_pool(folder: Path, size: int, steps: int) -> Path:
    """A one-lane 20 m/s road with ``size + steps + 1`` vehicles on the target curve (T = 1 s): room for a platoon
    of ``size`` whose leader leaves and whose tail takes one more vehicle, every step.  Writes the network, the
    route file and ``pool.json`` (their paths and the vehicles' ids, leader first) with the working tree's
    public functions."""
    from sumo_platoon import write_platoon_routes
    from sumo_platoon.sumo.prepare.network import build_network

    n = size + steps + 1
    length = 20.0 * n + 2000.0
    (folder / "pool.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>'
                                         f'<node id="c" x="{length + 5000}" y="0"/></nodes>\n')
    (folder / "pool.edg.xml").write_text('<edges><edge id="road" from="a" to="b" numLanes="1" speed="20"/>'
                                         '<edge id="down" from="b" to="c" numLanes="1" speed="20"/></edges>\n')
    net = build_network(folder / "pool.nod.xml", folder / "pool.edg.xml", folder / "pool.net.xml")
    routes = folder / "pool.rou.xml"
    ids = write_platoon_routes(routes, net, ["road", "down"], n, 1.0, 20.0 * n + 100.0)
    path = folder / "pool.json"
    path.write_text(json.dumps({"net": str(net), "routes": str(routes), "ids": ids}))
    return path


#: The motorway of the traffic part: (edge, length [m], limit [m/s]), three lanes each.
MOTORWAY = (("approach", 3000.0, 33.33), ("zone", 1000.0, 22.22), ("exit", 1000.0, 33.33))


def motorway_hour(folder: Path, seconds: float, per_hour: float, share: float = 1.0) -> Path:
    """``seconds`` of motorway demand (``per_hour`` cars an hour, random departures) on a 5 km three-lane road
    with a 1 km zone at 80 km/h; ``share`` of them automated (``[automation]``), no log, no detectors."""
    x, nodes, edges = 0.0, ['<node id="n0" x="0" y="0"/>'], []
    for k, (edge, length, limit) in enumerate(MOTORWAY):
        x += length
        nodes.append(f'<node id="n{k + 1}" x="{x:.0f}" y="0"/>')
        edges.append(f'<edge id="{edge}" from="n{k}" to="n{k + 1}" numLanes="3" speed="{limit}"/>')
    (folder / "motorway.nod.xml").write_text("<nodes>" + "".join(nodes) + "</nodes>\n")
    (folder / "motorway.edg.xml").write_text("<edges>" + "".join(edges) + "</edges>\n")
    route = " ".join(e for e, _, _ in MOTORWAY)
    (folder / "demand.rou.xml").write_text(
        '<routes>\n  <vType id="car" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1"/>\n'
        f'  <route id="through" edges="{route}"/>\n'
        f'  <flow id="cars" type="car" route="through" begin="0" end="{seconds:g}" '
        f'period="exp({per_hour / 3600:.6f})" departLane="best" departSpeed="desired"/>\n</routes>\n')
    path = folder / f"motorway_{seconds:g}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {seconds:.1f}
seed = 7
[network]
nodes = "motorway.nod.xml"
edges = "motorway.edg.xml"
[route]
edges = {json.dumps([e for e, _, _ in MOTORWAY])}
[traffic]
routes = ["demand.rou.xml"]
[automation]
share = {share}
seed = 1
log = false
[profile]
ramp_length = 500.0
[detectors]
enabled = false
[output]
vehicles = []
""")
    return path


def motorway_profile(ramp: float = 500.0) -> tuple[list, list]:
    """v_d's knots along :data:`MOTORWAY`: each limit, with a ramp of ``ramp`` [m] on the faster side of a change."""
    xs, vs, x = [0.0], [MOTORWAY[0][2]], 0.0
    for (_, length, limit), (_, _, after) in zip(MOTORWAY, MOTORWAY[1:]):
        x += length
        if after < limit:   # slowing down: the ramp ends where the slower edge starts
            xs += [x - ramp, x]
        else:               # speeding up: it starts there
            xs += [x, x + ramp]
        vs += [limit, after]
    total = sum(length for _, length, _ in MOTORWAY)
    return xs + [total + 1000.0], vs + [MOTORWAY[-1][2]]


def takeover_road(folder: Path, present: int, newcomers: int) -> Path:
    """``present`` cars spread over four lanes of a long 20 m/s road at t = 0, and ``newcomers`` more that depart
    on a fifth lane, one every 0.5 s from t = 1 s; every one automated (``[automation] share = 1``), no log."""
    per_lane = -(-present // 4)
    length = per_lane * 40.0 + 2000.0
    (folder / "road.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>'
                                         f'<node id="c" x="{length + 2000}" y="0"/></nodes>\n')
    (folder / "road.edg.xml").write_text('<edges><edge id="road" from="a" to="b" numLanes="5" speed="20"/>'
                                         '<edge id="down" from="b" to="c" numLanes="5" speed="20"/></edges>\n')
    rows = ['<vType id="car" length="5" minGap="2.5" sigma="0" speedDev="0" lcStrategic="-1" lcSpeedGain="0" '
            'lcKeepRight="0" lcCooperative="0"/>', '<route id="r" edges="road down"/>']
    rows += [f'<vehicle id="on.{k}" type="car" route="r" depart="0" departLane="{k % 4}" '
             f'departPos="{length - 500.0 - (k // 4) * 40.0:.1f}" departSpeed="20"/>' for k in range(present)]
    rows += [f'<vehicle id="new.{k}" type="car" route="r" depart="{1.0 + 0.5 * k:.1f}" departLane="4" '
             'departPos="0" departSpeed="20"/>' for k in range(newcomers)]
    (folder / "road.rou.xml").write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    path = folder / f"takeover_{present}.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {1.0 + 0.5 * newcomers + 0.5:.1f}
[network]
nodes = "road.nod.xml"
edges = "road.edg.xml"
[route]
edges = ["road", "down"]
[traffic]
routes = ["road.rou.xml"]
[automation]
share = 1.0
log = false
[detectors]
enabled = false
[output]
vehicles = []
""")
    return path


def cacc_routes(routes: Path, time_headway: float, length: float) -> str:
    """The route file with the platoon's vType replaced by SUMO's CACC at tau = T."""
    cacc = (f'<vType id="platoon_type" carFollowModel="CACC" tau="{time_headway}" length="{length}" minGap="0" '
            'accel="2.6" decel="4.5" emergencyDecel="9" speedFactor="1" speedDev="0" sigma="0"/>')
    return re.sub(r"<vType [^>]*/>", cacc, routes.read_text(), count=1)



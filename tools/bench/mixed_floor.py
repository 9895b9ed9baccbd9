"""The floor of any per-step controller in Python on simpla's demand, as a whole process:
``python tools/bench/mixed_floor.py SUMO_ARGS... --until END``.

SUMO runs over libsumo on the demand of ``simpla_peer/motorway_mixed.rou.xml``.  Each connected car (vType
``car_connected``, 30 % of the cars) is taken over as it departs (speed mode 25, lane-change mode 1621).  Then each
step every connected car's odometer, speed and leader (150 m) are read and its speed is set to the speed read.
There is no law, no platoon, no log and no output: only the calls any controller of those cars must make.
"""
from __future__ import annotations

import argparse
import sys
from collections import deque
from itertools import repeat

import libsumo
import numpy as np

CONNECTED = "car_connected"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--until", type=float, required=True, help="SUMO time to stop at [s]")
    args, sumo_args = ap.parse_known_args(argv)
    compiled = libsumo._libsumo
    distance, speed, leader = compiled.vehicle_getDistance, compiled.vehicle_getSpeed, compiled.vehicle_getLeader
    set_speed = compiled.vehicle_setSpeed
    sim, vehicle = libsumo.simulation, libsumo.vehicle
    libsumo.start(["sumo", *sumo_args])
    step = sim.getDeltaT()
    ids: list[str] = []
    while sim.getTime() < args.until - step / 2:
        arrived = sim.getArrivedIDList()
        if arrived:
            gone = set(arrived)
            ids = [i for i in ids if i not in gone]
        for vid in sim.getDepartedIDList():
            if vehicle.getTypeID(vid) == CONNECTED:
                vehicle.setSpeedMode(vid, 25)
                vehicle.setLaneChangeMode(vid, 1621)
                ids.append(vid)
        n = len(ids)
        if n:
            np.fromiter(map(distance, ids), float, n)
            v = np.fromiter(map(speed, ids), float, n)
            deque(map(leader, ids, repeat(150.0, n)), maxlen=0)
            deque(map(set_speed, ids, v.tolist()), maxlen=0)
        libsumo.simulationStep()
    libsumo.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

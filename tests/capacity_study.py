"""A small capacity study on a short lane drop, for the tests: a few cases of real SUMO, short demand."""
from __future__ import annotations

from pathlib import Path

from sumo_platoon.scenario.lane_drop import LaneDropRoad, lane_drop_files

#: A short 2 -> 1 lane drop: 1.2 km of approach, a 100 m taper, 400 m of zone, 200 m of exit.
SHORT_ROAD = LaneDropRoad(2, 1, approach_length=1200.0, taper_length=100.0, zone_length=400.0, exit_length=200.0)

#: Five minutes: the demand rises above the closure's capacity in 1.5 and stays there; drivers who decide every
#: second (a queue forms at every seed).
STUDY = """[base]
nodes = "road.nod.xml"
edges = "road.edg.xml"

[demand]
times = {times}
flows = {flows}

[study]
controllers = {controllers}
shares = {shares}
seeds = {seeds}
step_length = 0.2

[human]
actionStepLength = 1.0

[measures]
interval = 30.0
loop_position = 300.0
queue_detector = 1000.0
sustain = 2
persist = 3
"""


#: The demand's times [s] and flows [veh/h] (``[demand]``) unless a test gives its own.
TIMES, FLOWS = "[0.0, 90.0, 300.0]", "[1200.0, 3200.0, 3200.0]"


def write_study(folder: Path, controllers='["human", "cacc"]', shares="[0.0, 1.0]", seeds=2, extra: str = "",
                road: LaneDropRoad = SHORT_ROAD, times: str = TIMES, flows: str = FLOWS) -> Path:
    """The road's files and a study of it in ``folder``; ``extra`` is appended to the study file."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in lane_drop_files(road).items():
        if name != "study.toml":
            (folder / name).write_text(text, encoding="utf-8")
    path = folder / "study.toml"
    text = STUDY.format(controllers=controllers, shares=shares, seeds=seeds, times=times, flows=flows)
    path.write_text(text + extra, encoding="utf-8")
    return path

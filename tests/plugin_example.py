"""The platoon controller in a user's own traci loop (add --gui to watch it in sumo-gui).

    python tests/plugin_example.py RUN_DIR [--gui]

RUN_DIR is a folder written by ``sumo-platoon run``; this script drives its network and
route file with its own traci loop and compares its trajectories with the run's
(``tests/test_plugin.py``: the same, to the last digit).
"""
import json
import sys

import pandas as pd
import traci
from sumo_platoon import attach_platoon
from sumo_platoon.io.trajectories import read_trajectories
from sumo_platoon.sumo.prepare.network import sumo_binary

run = sys.argv[1]
sc = json.load(open(f"{run}/scenario.json"))
dt, end = sc["simulation"]["step_length"], sc["simulation"]["end"]
traci.start([sumo_binary("sumo-gui" if "--gui" in sys.argv else "sumo"), "-n", f"{run}/network.net.xml",
             "-r", f"{run}/platoon.rou.xml", "--step-length", str(dt), "--no-step-log", "true",
             "--collision.action", "warn", "--collision.mingap-factor", "0"])
traci.simulationStep()                      # SUMO inserts the platoon
ids = [f"{sc['platoon']['id']}.{i + 1}" for i in range(sc["platoon"]["vehicles"])]
platoon = attach_platoon(traci, ids, sc["platoon"]["time_headway"], ramp_length=sc["profile"]["ramp_length"])
traci.addStepListener(platoon.listener())   # steps the platoon after every simulationStep
log = [platoon.step()]                      # the first command, before the first move
while traci.simulation.getTime() < end - 1.5 * dt and platoon.last_state is not None:
    traci.simulationStep()
    log.append(platoon.last_state)
traci.close()

mine = pd.concat(pd.DataFrame({"time": s.time, "vehicle": s.ids, "x": s.x, "speed": s.speed}) for s in log if s)
theirs = read_trajectories(run, ["time", "vehicle", "x", "speed"])
both = mine.merge(theirs, on=["time", "vehicle"], suffixes=("", "_run"))
print(f"rows compared: {len(both)} of {len(theirs)}; max |dx| = {(both.x - both.x_run).abs().max():.3g} m, "
      f"max |dv| = {(both.speed - both.speed_run).abs().max():.3g} m/s")

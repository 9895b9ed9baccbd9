"""The SUMO layer: everything that runs a simulation, in rooms.  :mod:`.kernel` is the only module that imports
libsumo/traci.

- :mod:`.kernel`    start, step, batched reads and writes of vehicles (libsumo or traci)
- :mod:`.prepare`   before SUMO starts: the network, the route file, vehicle types, speed signs, the demand,
                    SUMO's command line
- :mod:`.step`      one step of every controlled vehicle: the fleet, its drivers and their laws, the roads and
                    what changes them, automated vehicles in traffic
- :mod:`.run`       a scenario run: its loop, its supervision (phases, signals, status), its outputs and summary,
                    run hooks, sumo-gui
- :mod:`.readouts`  what SUMO and the run leave in a run folder, read back: the detectors, the folder's contents
- :mod:`.process`   runs in processes of their own: a child run, SUMO in a supervised fork
- :mod:`.plugin`    ``attach_platoon``, ``write_platoon_routes``: the fleet in your own simulation
"""

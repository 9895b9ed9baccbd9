"""The SUMO layer: everything that runs a simulation, in rooms that are layers (each imports only the rooms
listed above it).  :mod:`.kernel` is the only module that imports
libsumo/traci.

- :mod:`.kernel`    start, step, batched reads and writes of vehicles (libsumo or traci)
- :mod:`.process`   processes of their own: a child run started, SUMO in a supervised fork
- :mod:`.route`     the route coordinate: a network read, route edges on it, v_d per route and lane, lane moves
- :mod:`.prepare`   before SUMO starts: the network, the route file, vehicle types, speed signs, the demand,
                    SUMO's command line
- :mod:`.step`      one step of every controlled vehicle: the fleet, its drivers and their laws, the roads and
                    what changes them, automated vehicles in traffic
- :mod:`.readouts`  what SUMO and the run leave in a run folder, read back: the detectors, the folder's contents
- :mod:`.run`       a scenario run: its loop, its supervision (phases, signals, status), its outputs and summary,
                    run hooks, sumo-gui
- :mod:`.plugin`    ``attach_platoon``, ``write_platoon_routes``: the fleet in your own simulation
"""

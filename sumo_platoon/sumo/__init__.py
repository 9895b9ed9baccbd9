"""The SUMO layer: everything that runs a simulation.  :mod:`.kernel` is the only module that imports libsumo/traci.

- :mod:`.kernel`       start, step, batched reads and writes of vehicles (libsumo or traci)
- :mod:`.network`      netconvert, and the route coordinate of a ``.net.xml``
- :mod:`.models`       vehicle types: the paper's law, or one of SUMO's car-following models
- :mod:`.routes`       the platoon's route file (exact insertion)
- :mod:`.prepare`      network, profiles, initial states and route file before SUMO starts
- :mod:`.controller`   the one platoon controller (and the read-only one for SUMO's models)
- :mod:`.leaders`      who each member follows: the member ahead, or a radar
- :mod:`.limits`       v_d rebuilt when a lane limit changes (speed signs, ``setMaxSpeed``)
- :mod:`.closure`      the whole platoon leaving a closed lane
- :mod:`.permissions`  lane closures SUMO makes during a run (rerouters, ``lane.setDisallowed``)
- :mod:`.speed_signs`  variable speed signs checked before SUMO starts
- :mod:`.detectors`    SUMO's E1/E2 detectors: placement, outputs, the run folder's validation
- :mod:`.hooks`        extension points of a run (detectors, emissions, your own)
- :mod:`.command`      SUMO's command line
- :mod:`.sumocfg`      the command line with a ``.sumocfg``, ``[sumo] options`` and SUMO's fcd-output
- :mod:`.gui`          sumo-gui: its options, the display check, members coloured by the law's branch
- :mod:`.run`          the run loop: start, step, finish, and the summary
- :mod:`.plugin`       ``attach_platoon``, ``write_platoon_routes``: the controller in your own simulation
- :mod:`.child`        one run in a child process (one libsumo per process)
- :mod:`.equilibrium`  each SUMO model's own steady-state gap, measured
"""

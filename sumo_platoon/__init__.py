"""sumo_platoon: the switched platoon feedback of Arefizadeh, Talebpour and Zelenko
driving platoons through work zones in Eclipse SUMO.

Rooms of the package:

- :mod:`sumo_platoon.control`    the switched feedback law (pure numpy)
- :mod:`sumo_platoon.profile`    the desired speed profile v_d(x) (pure numpy)
- :mod:`sumo_platoon.network`    netconvert and route geometry from ``.net.xml``
- :mod:`sumo_platoon.platoon`    the initial state and its placement
- :mod:`sumo_platoon.plugin`     the controller attached to a user's own simulation (by ids)
- :mod:`sumo_platoon.vss`        speed limits that change: speed signs, v_d rebuilt in time
- :mod:`sumo_platoon.traffic`    background traffic and additional files
- :mod:`sumo_platoon.closure`    the whole platoon leaving a closed lane
- :mod:`sumo_platoon.kernel`     the only module that talks to libsumo/traci
- :mod:`sumo_platoon.simulation` the stepping loop and the run folder
- :mod:`sumo_platoon.metrics`    run metrics (pure)
- :mod:`sumo_platoon.detectors`  SUMO's E1/E2 detectors: placement, outputs
- :mod:`sumo_platoon.validation` the steady state q = 1/T, k = 1/(T v_d) against them (pure)
- :mod:`sumo_platoon.outputs`    streamed and atomic outputs
- :mod:`sumo_platoon.scenario`   the TOML scenario schema and its validation
- :mod:`sumo_platoon.cli`        the ``sumo-platoon`` command
"""
__version__ = "0.1.0"

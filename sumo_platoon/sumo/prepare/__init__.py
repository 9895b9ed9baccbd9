"""Everything a run needs before SUMO starts.

- :mod:`.inputs`       the scenario prepared: the network, each platoon's geometry, v_d and start, the route file
- :mod:`.network`      netconvert and SUMO's programs (the route coordinate is :mod:`sumo_platoon.sumo.route`)
- :mod:`.routes`       the platoons' route file (exact insertion)
- :mod:`.models`       vehicle types: the paper's law, or one of SUMO's car-following models
- :mod:`.speed_signs`  variable speed signs checked before SUMO starts
- :mod:`.demand`       the route files' vTypes, flows and routes (for ``[automation]``)
- :mod:`.equilibrium`  each SUMO model's own steady-state gap, measured
- :mod:`.command`      SUMO's command line
- :mod:`.sumocfg`      the command line with a ``.sumocfg``, ``[sumo] options`` and SUMO's fcd-output
- :mod:`.capacity`     a capacity case's SUMO inputs: the closure found, its detectors, the demand, the vTypes
"""

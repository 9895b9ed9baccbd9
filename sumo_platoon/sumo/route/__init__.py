"""The route coordinate, below ``prepare/``, ``step/`` and ``readouts/`` (which all locate vehicles with it).

- :mod:`.network`     a ``.net.xml`` read, each route edge's place on the route coordinate, a route's stretches
- :mod:`.profiles`    v_d of every route and lane the automated vehicles drive, in one stack
- :mod:`.lane_moves`  the whole platoon leaving a lane that ends or is closed, planned on its route
"""

"""Experiments built of many runs, each in its own process: comparisons of models and parameter sweeps.

- :mod:`.compare`  one scenario driven by the paper's law and by SUMO's own car-following models
- :mod:`.sweep`    a grid of scenario variants, locally or on a Dask cluster
- :mod:`.replica`  SUMO's position update in numpy: the real controller on many settings without SUMO
"""

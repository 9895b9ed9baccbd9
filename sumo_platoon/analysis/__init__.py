"""The analysis layer: what a run measured, as pure functions of arrays and tables (no SUMO, no files).

- :mod:`.metrics`           per-vehicle running extremes of a run, headway bands, decay envelopes
- :mod:`.comparison`        the head-to-head metrics of a comparison (every model measured alike)
- :mod:`.string_stability`  error peaks along the platoon after a perturbation
- :mod:`.validation`        detector readings against the steady state q = 1/T, k = 1/(T v_d)
- :mod:`.theorem`           a run's figures beside the theorem's bounds
"""

"""The analysis layer: what a run measured, as pure functions of arrays and tables (no SUMO, no files).

- :mod:`.metrics`           per-vehicle running extremes of a run, headway bands, decay envelopes
- :mod:`.comparison`        the head-to-head metrics of a comparison (every model measured alike)
- :mod:`.string_stability`  error peaks along the platoon after a perturbation
- :mod:`.passage`           what the target curve predicts at a fixed place: passage headway, flow, density
- :mod:`.validation`        detector readings against that prediction, with a verdict each
- :mod:`.verdicts`          holds / predicted / fails / not reached, for detectors and the theorem table
- :mod:`.theorem`           a run's figures beside the theorem's bounds, Lemma 1 vehicle by vehicle
"""

"""The step: every controlled vehicle, read, driven and applied once per SUMO step, as one set of arrays.

- :mod:`.fleet`        the one stepper (:class:`~.fleet.Fleet`) and its platoons, views on it
- :mod:`.drivers`      who drives a platoon: the law (chosen once) with its estimate, or SUMO's model
- :mod:`.leaders`      who each member follows: the member ahead, or a radar
- :mod:`.road`         a platoon's lanes and v_d, and what changes them during a run:
- :mod:`.limits`       lane limits that change (speed signs, ``setMaxSpeed``): v_d rebuilt
- :mod:`.closures`     lane closures SUMO makes (rerouters, ``lane.setDisallowed``): the lanes planned again
- :mod:`.lanes`        the log's lanes taken from the route
- :mod:`.state`        what a step produced
- :mod:`.setup`        a platoon of the fleet from its scenario tables
"""

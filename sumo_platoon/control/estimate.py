"""The estimate stage, per vehicle place: what the law sees of its own state and of the vehicle ahead (pure numpy).

An :class:`Estimator` holds the models that keep state from step to step between the truth and the law:

- the sensor's noise and delay line (:class:`~sumo_platoon.control.options.Sensor`);
- the predictor of the present from the delayed measurements, with its radar filter
  (:class:`~sumo_platoon.control.delay.DelayPredictor`, ``[sensor] compensation = "predictor"``);
- the V2V channel that carries each vehicle's command to its follower
  (:class:`~sumo_platoon.control.delay.V2VChannel`).

Its state is indexed by 0-based vehicle places.  A platoon's places are its members; the automated vehicles
in traffic take a place when they are taken over and give it back when they leave.  :meth:`Estimator.grow`
makes room for more places, and :meth:`Estimator.clear` starts places afresh: a new vehicle in them, or a new
vehicle ahead of them (:meth:`Estimator.restart`: what was measured of the old one is forgotten, and the delay
builds up again).

Per step the caller does::

    x, y, x_ahead, y_ahead = est.estimate(idx, x, y, x_ahead, y_ahead)   # before the law
    ...                                                                   # law, actuator, caps, apply
    est.commit(idx, command, applied)                                    # what was applied
"""
from __future__ import annotations

import numpy as np

from .delay import predictor_for
from .options import ControlOptions, Sensor


class Estimator:
    """Sensor, predictor and V2V for ``n`` vehicle places under ``options`` (step length ``dt`` [s]).

    ``exact`` is True when the law sees the truth (no noise, no delay): :meth:`estimate` is then not needed.
    ``source`` is the predictor's :data:`~sumo_platoon.control.delay.SOURCE_V2V` /
    :data:`~sumo_platoon.control.delay.SOURCE_RADAR` / :data:`~sumo_platoon.control.delay.SOURCE_NONE` of the
    last estimate, per row (None without a predictor).
    """

    def __init__(self, n: int, options: ControlOptions, dt: float):
        self.exact = options.senses_exactly
        self.sensor = Sensor(n, options, dt)
        self.predictor, self.channel = predictor_for(n, options, dt) \
            if options.compensation and not self.exact else (None, None)
        self.source = None
        self.size = n

    @property
    def keeps_state(self) -> bool:
        """True when what was applied must be recorded every step (the predictor's history, V2V)."""
        return self.predictor is not None

    def grow(self, n: int) -> None:
        """Room for ``n`` vehicle places."""
        if n <= self.size:
            return
        self.sensor.grow(n)
        if self.predictor is not None:
            self.predictor.grow(n)
        if self.channel is not None:
            self.channel.grow(n)
        self.size = n

    def clear(self, idx) -> None:
        """The places ``idx`` start afresh (a new vehicle in them): nothing measured, nothing sent."""
        idx = np.asarray(idx, dtype=np.intp)
        if not idx.size:
            return
        self.sensor.clear(idx)
        if self.predictor is not None:
            self.predictor.clear(idx)
        if self.channel is not None:
            self.channel.clear(idx)

    def restart(self, idx) -> None:
        """The places ``idx`` have a new vehicle ahead: what was measured of the old one is forgotten (the delay
        builds up again, the filter restarts); the messages they sent their own followers stay."""
        idx = np.asarray(idx, dtype=np.intp)
        if not idx.size:
            return
        self.sensor.clear(idx)
        if self.predictor is not None:
            self.predictor.clear(idx, sent=False)

    def estimate(self, idx, x, y, x_ahead, y_ahead, ahead=None, sender=None):
        """What the law sees of (x, y, x_ahead, y_ahead) for the places ``idx``: the sensor's noisy, delayed
        measurement, or with the predictor its estimate of the present.

        ``ahead`` names each row's vehicle ahead (a number >= 0, -1 for none; by default the row before it) and
        ``sender`` its V2V place (-1: it sends nothing; by default ``ahead``): see
        :meth:`~sumo_platoon.control.delay.DelayPredictor.predict`.
        """
        x, y, x_ahead, y_ahead = self.sensor.measure(idx, x, y, x_ahead, y_ahead)
        if self.predictor is None:
            return x, y, x_ahead, y_ahead
        if self.channel is not None:
            self.predictor.listen(self.channel.deliver(self.predictor.k))
        p = self.predictor.predict(idx, x, y, x_ahead, y_ahead, ahead, sender)
        self.source = p.source
        return p.x, p.y, p.x_ahead, p.y_ahead

    def commit(self, idx, command, applied) -> None:
        """Record the step: the law's command and the acceleration really applied [m/s^2] of the places ``idx``
        (the predictor's history; the message each sends its follower over V2V)."""
        if self.predictor is None:
            return
        k = self.predictor.k
        a = self.predictor.record(idx, command, applied=applied)
        if self.channel is not None:
            self.channel.send(k, idx, command, a)

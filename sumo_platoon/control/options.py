"""Options of the generalized controller and the realism models (pure numpy).

:class:`ControlOptions` collects, per vehicle, the decay laws and gains of
the two errors, the spacing policy, the discretization, the actuator limits
and lag, and the sensor noise and delay.  A scenario builds them with
:meth:`sumo_platoon.scenario.Scenario.control_options`; the paper's law alone
is :meth:`ControlOptions.paper`.  :class:`Actuator` and :class:`Sensor` hold
the state those models carry from one step to the next.
:class:`~sumo_platoon.sumo.step.drivers.LawDriver` uses them when it
computes and applies a command.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .law import LINEAR

#: Per-vehicle law settings: a scenario's ``[controller]`` keys, and what an override may set.
LAW_KEYS = ("speed_law", "speed_gain", "speed_scale", "spacing_law", "spacing_gain", "spacing_scale")


@dataclass(frozen=True)
class V2VOptions:
    """A V2V channel that carries each vehicle's command to its follower (see :mod:`.delay`)."""

    rate: float           # messages per second [Hz]
    latency: float        # [s]
    loss_rate: float      # long-run share of messages lost
    burst_length: float   # mean number of messages lost in a row
    seed: int             # seed of the Gilbert-Elliott loss


@dataclass
class ControlOptions:
    """Everything beyond the paper's law, per vehicle where it can differ.

    Arrays have one entry per platoon vehicle (leader first); the names are
    the scenario's ``[controller]``, ``[actuator]`` and ``[sensor]`` keys.
    """

    speed_law: np.ndarray       # decay-law code of e1 (law.DECAY_LAWS)
    speed_gain: np.ndarray      # k of e1 [1/s]
    speed_scale: np.ndarray     # e0 of e1 [m/s]
    spacing_law: np.ndarray     # decay-law code of e2
    spacing_gain: np.ndarray    # k of e2 [1/s]
    spacing_scale: np.ndarray   # e0 of e2 [m]
    standstill: bool = False    # gap = s0 + T*v bumper to bumper (else the paper's front to front)
    standstill_distance: float = 0.0   # s0 [m]
    step_exact: bool = False
    ballistic: bool = False     # SUMO's position update (for the step-exact solve)
    max_accel: float = np.inf   # [m/s^2]
    max_decel: float = np.inf   # braking limit, a positive number [m/s^2]
    lag: float = 0.0            # actuator time constant tau [s]
    gap_noise: float = 0.0      # std of the measured gap [m]
    speed_noise: float = 0.0    # std of the measured speeds [m/s]
    delay: float = 0.0          # sensor delay [s]
    seed: int = 0
    compensation: bool = False  # the law acts on the predicted present (control.delay.DelayPredictor)
    jerk_psd: float = 0.0       # the filter's model: spectral density of the predecessor's jerk [m^2/s^5]
    model_accel_psd: float = 0.0   # ... and of the own acceleration the actuator model misses [m^2/s^3]
    v2v: V2VOptions | None = None  # commands received from the vehicle ahead (with compensation)
    law: object = None          # a user's law (user_law.UserLaw) in place of the paper's; None: the paper's

    @classmethod
    def paper(cls, n: int) -> "ControlOptions":
        """The published law: linear decay with rate 1 on both errors, nothing else."""
        one = np.ones(n)
        code = np.full(n, LINEAR)
        return cls(code, one, one.copy(), code.copy(), one.copy(), one.copy())

    @property
    def linear(self) -> bool:
        return bool(np.all(self.speed_law == LINEAR) and np.all(self.spacing_law == LINEAR))

    @property
    def paper_feedback(self) -> bool:
        """True when the law itself is the paper's switched feedback, possibly with gains."""
        return self.linear and not self.standstill and not self.step_exact and self.law is None

    @property
    def senses_exactly(self) -> bool:
        return self.gap_noise == 0 and self.speed_noise == 0 and self.delay == 0

    @property
    def actuates_exactly(self) -> bool:
        return not (np.isfinite(self.max_accel) or np.isfinite(self.max_decel) or self.lag > 0)

    def resized(self, n: int) -> "ControlOptions":
        """The same options for n vehicles: the per-vehicle settings of those beyond the old size are the last
        vehicle's (a vehicle that joins at the tail drives like the one it follows)."""
        from dataclasses import replace

        def fit(a):
            a = np.asarray(a)
            return a[:n] if a.size >= n else np.concatenate((a, np.repeat(a[-1:], n - a.size)))

        return replace(self, **{k: fit(getattr(self, k)) for k in LAW_KEYS})

    def spacing_offset(self, vehicle_length: float) -> float:
        """What the spacing error subtracts besides T*y: 0 (paper) or length + s0 [m]."""
        return float(vehicle_length) + self.standstill_distance if self.standstill else 0.0

def grown(a: np.ndarray, n: int, fill, axis: int = 0) -> np.ndarray:
    """``a`` with room for ``n`` vehicles along ``axis``: the new places hold ``fill`` (never shrunk)."""
    more = n - a.shape[axis]
    if more <= 0:
        return a
    shape = list(a.shape)
    shape[axis] = more
    return np.concatenate((a, np.full(shape, fill, dtype=a.dtype)), axis=axis)


class Actuator:
    """Acceleration saturation, then a first-order lag, per vehicle.

    The applied acceleration a follows the (saturated) command c by
    ``tau*a' = c - a``, integrated exactly over a step with c held constant.
    Its state is one number per vehicle place: :meth:`grow` makes room, :meth:`clear` starts a place afresh
    (a vehicle taken over at rest in the lag: its applied acceleration 0).
    """

    def __init__(self, n: int, options: ControlOptions, dt: float):
        self.lo = -options.max_decel
        self.hi = options.max_accel
        self.blend = 1.0 - np.exp(-dt / options.lag) if options.lag > 0 else 1.0
        self.accel = np.zeros(n)

    def grow(self, n: int) -> None:
        """Room for ``n`` vehicle places."""
        self.accel = grown(self.accel, n, 0.0)

    def clear(self, idx) -> None:
        """The places ``idx`` start afresh (a new vehicle in them)."""
        self.accel[idx] = 0.0

    def apply(self, idx, accel):
        """Applied acceleration [m/s^2] of the vehicles ``idx`` (0-based) for a command.

        Pure: the lag's state moves on only with :meth:`commit`, so a caller may
        recompute a command within a step.
        """
        c = np.clip(accel, self.lo, self.hi)
        return self.accel[idx] + (c - self.accel[idx]) * self.blend

    def commit(self, idx, applied) -> None:
        """Record the acceleration [m/s^2] really applied over the step just commanded."""
        self.accel[idx] = applied


class Sensor:
    """Measured gap and speeds: seeded Gaussian noise, then a delay of whole steps.

    The delay line is a ring of the last D + 1 measurements of every vehicle place.  A place measured for
    fewer steps than D sees its oldest measurement (its first), so the delay a vehicle sees is
    ``min(D, steps measured)``, as :class:`~sumo_platoon.control.delay.DelayPredictor` counts it.
    :meth:`grow` makes room for more places, :meth:`clear` starts places afresh (a new vehicle, or a new
    vehicle ahead: what was measured of the old one is forgotten).
    """

    def __init__(self, n: int, options: ControlOptions, dt: float):
        self.seed = options.seed
        self._rng = None   # made at the first measurement: importing numpy.random costs 30 ms
        self.gap_noise = options.gap_noise
        self.speed_noise = options.speed_noise
        self.steps = int(round(options.delay / dt))
        self.n = n
        self.k = 0                                          # measurements so far
        self.ring = np.full((self.steps + 1, 4, n), np.nan)   # (step % (D+1), [x, y, x_ahead, y_ahead], place)
        self.seen = np.zeros(n, dtype=np.int64)             # measurements of each place since it was cleared

    @property
    def rng(self) -> np.random.Generator:
        """The noise's generator, seeded with ``[sensor] seed``."""
        if self._rng is None:
            self._rng = np.random.default_rng(self.seed)
        return self._rng

    def grow(self, n: int) -> None:
        """Room for ``n`` vehicle places."""
        self.ring = grown(self.ring, n, np.nan, axis=2)
        self.seen = grown(self.seen, n, 0)
        self.n = max(self.n, n)

    def clear(self, idx) -> None:
        """The places ``idx`` start afresh: their next measurement is undelayed, then the delay builds up."""
        self.seen[idx] = 0

    def measure(self, idx, x, y, x_ahead, y_ahead):
        """What the controller sees of (x, y, x_ahead, y_ahead) for the vehicles ``idx``."""
        k = idx.size
        gap = x_ahead - x + self.gap_noise * self.rng.standard_normal(k)
        y_m = y + self.speed_noise * self.rng.standard_normal(k)
        ya_m = y_ahead + self.speed_noise * self.rng.standard_normal(k)
        size = self.steps + 1
        now = self.ring[self.k % size]
        now[:, idx] = np.vstack([x, y_m, x + gap, ya_m])
        seen = self.seen[idx]
        self.seen[idx] = seen + 1
        old = self.ring[(self.k - np.minimum(seen, self.steps)) % size, :, idx]   # (places, 4)
        self.k += 1
        return old[:, 0], old[:, 1], old[:, 2], old[:, 3]

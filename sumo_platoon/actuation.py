"""Options of the generalized controller and the realism models (pure numpy).

:class:`ControlOptions` collects, per vehicle, the decay laws and gains of
the two errors, the spacing policy, the discretization, the actuator limits
and lag, and the sensor noise and delay, from a scenario's ``[controller]``,
``[actuator]`` and ``[sensor]`` tables.  :class:`Actuator` and
:class:`Sensor` hold the state those models carry from one step to the next.
:class:`~sumo_platoon.controller.PlatoonController` uses them in ``law()``
and ``command()``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .control import DECAY_LAWS, LINEAR

#: [controller] keys that a per-vehicle override may set.
LAW_KEYS = ("speed_law", "speed_gain", "speed_scale", "spacing_law", "spacing_gain", "spacing_scale")


@dataclass
class ControlOptions:
    """Everything beyond the paper's law, per vehicle where it can differ.

    Arrays have one entry per platoon vehicle (leader first).
    """

    law1: np.ndarray            # decay-law code of e1
    k1: np.ndarray              # [1/s]
    e01: np.ndarray             # [m/s]
    law2: np.ndarray            # decay-law code of e2
    k2: np.ndarray              # [1/s]
    e02: np.ndarray             # [m]
    standstill: bool = False    # gap = s0 + T*v bumper to bumper (else the paper's front to front)
    s0: float = 0.0             # standstill distance [m]
    step_exact: bool = False
    ballistic: bool = False     # SUMO's position update (for the step-exact solve)
    max_accel: float = np.inf   # [m/s^2]
    max_decel: float = np.inf   # braking limit, a positive number [m/s^2]
    lag: float = 0.0            # actuator time constant tau [s]
    gap_noise: float = 0.0      # std of the measured gap [m]
    speed_noise: float = 0.0    # std of the measured speeds [m/s]
    delay: float = 0.0          # sensor delay [s]
    seed: int = 0

    @classmethod
    def paper(cls, n: int) -> "ControlOptions":
        """The published law: linear decay with rate 1 on both errors, nothing else."""
        one = np.ones(n)
        code = np.full(n, LINEAR)
        return cls(code, one, one.copy(), code.copy(), one.copy(), one.copy())

    @classmethod
    def from_scenario(cls, sc: dict, platoon: dict | None = None) -> "ControlOptions":
        """Options of a validated scenario (see scenario.SCHEMA for the keys) for one platoon.

        ``platoon`` is that platoon's table (default ``[platoon]``); the
        ``[controller]``, ``[actuator]`` and ``[sensor]`` tables apply to every platoon.
        """
        n = (platoon or sc["platoon"])["vehicles"]
        c, a, s = sc["controller"], sc["actuator"], sc["sensor"]
        per = {key: np.full(n, c[key], dtype=object) for key in LAW_KEYS}
        for ov in c["overrides"]:
            for key in LAW_KEYS:
                if key in ov:
                    per[key][ov["vehicle"] - 1] = ov[key]

        def code(v):
            return np.array([DECAY_LAWS.index(x) for x in v])

        return cls(code(per["speed_law"]), per["speed_gain"].astype(float), per["speed_scale"].astype(float),
                   code(per["spacing_law"]), per["spacing_gain"].astype(float),
                   per["spacing_scale"].astype(float),
                   standstill=c["spacing_policy"] == "standstill", s0=float(c["standstill_distance"]),
                   step_exact=c["discretization"] == "step_exact",
                   ballistic=sc["simulation"]["integrator"] == "ballistic",
                   max_accel=_limit(a["max_accel"]), max_decel=_limit(a["max_decel"]), lag=float(a["lag"]),
                   gap_noise=float(s["gap_noise"]), speed_noise=float(s["speed_noise"]),
                   delay=float(s["delay"]), seed=int(s["seed"]))

    @property
    def linear(self) -> bool:
        return bool(np.all(self.law1 == LINEAR) and np.all(self.law2 == LINEAR))

    @property
    def paper_feedback(self) -> bool:
        """True when the law itself is the paper's switched feedback, possibly with gains."""
        return self.linear and not self.standstill and not self.step_exact

    @property
    def senses_exactly(self) -> bool:
        return self.gap_noise == 0 and self.speed_noise == 0 and self.delay == 0

    @property
    def actuates_exactly(self) -> bool:
        return not (np.isfinite(self.max_accel) or np.isfinite(self.max_decel) or self.lag > 0)

    def spacing_offset(self, vehicle_length: float) -> float:
        """What the spacing error subtracts besides T*y: 0 (paper) or length + s0 [m]."""
        return float(vehicle_length) + self.s0 if self.standstill else 0.0


def _limit(v) -> float:
    return np.inf if v is None else float(v)


class Actuator:
    """Acceleration saturation, then a first-order lag, per vehicle.

    The applied acceleration a follows the (saturated) command c by
    ``tau*a' = c - a``, integrated exactly over a step with c held constant.
    """

    def __init__(self, n: int, options: ControlOptions, dt: float):
        self.lo = -options.max_decel
        self.hi = options.max_accel
        self.blend = 1.0 - np.exp(-dt / options.lag) if options.lag > 0 else 1.0
        self.accel = np.zeros(n)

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
    """Measured gap and speeds: seeded Gaussian noise, then a delay of whole steps."""

    def __init__(self, n: int, options: ControlOptions, dt: float):
        self.rng = np.random.default_rng(options.seed)
        self.gap_noise = options.gap_noise
        self.speed_noise = options.speed_noise
        self.steps = int(round(options.delay / dt))
        self.n = n
        self.buffer: deque = deque(maxlen=self.steps + 1)

    def measure(self, idx, x, y, x_ahead, y_ahead):
        """What the controller sees of (x, y, x_ahead, y_ahead) for the vehicles ``idx``."""
        k = idx.size
        gap = x_ahead - x + self.gap_noise * self.rng.standard_normal(k)
        y_m = y + self.speed_noise * self.rng.standard_normal(k)
        ya_m = y_ahead + self.speed_noise * self.rng.standard_normal(k)
        row = np.full((4, self.n), np.nan)
        row[:, idx] = np.vstack([x, y_m, x + gap, ya_m])
        if not self.buffer:
            self.buffer.extend([row] * (self.steps + 1))
        self.buffer.append(row)
        old = self.buffer[0][:, idx]
        # a vehicle seen for fewer steps than the delay falls back on the oldest it has
        old = np.where(np.isnan(old[0]) & ~np.isnan(row[0, idx]), row[:, idx], old)
        return old[0], old[1], old[2], old[3]

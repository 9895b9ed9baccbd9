"""A run's signed robustness: how far from failing it stayed (> 0), or how badly it failed (< 0).

A falsifier minimises it and the battery reports it as a test's margin.  Every figure comes from a run's
``summary.json`` entries (the safety measures of :mod:`sumo_platoon.analysis.safety`, the collision events),
read here as a plain mapping: no SUMO, no files.

- ``gap``: the smallest bumper gap of a controlled vehicle to whatever is ahead [m]; with a collision, minus
  the relative speed of the first impact [m/s] (the harder, the lower);
- ``ttc``: the smallest time to collision [s]; with a collision, minus the impact speed [m/s];
- ``rss``: the smallest margin to RSS's safe distance [m] (negative already where the gap is below it); with a
  collision, the lower of that and minus the impact speed;
- ``string``: 1 - the largest ratio of string stability's peaks (negative: the disturbance grows).

A collision always makes ``gap`` and ``ttc`` negative and a run without one leaves them at 0 or above, so the
sign says whether a controlled vehicle touched another.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

OBJECTIVES = ("gap", "ttc", "rss", "string")
#: [m/s] the least harm a collision counts: a touch at equal speeds is still below 0.
MIN_HARM_MPS = 1e-3
#: The reference driver of a cut-in (EU 2022/1426 Annex III, the TTC table of its cut-in test: 0.48 s at
#: 10 km/h, 0.71 s at 20 km/h, ... 1.64 s at 60 km/h, which is TTC = 0.25 s + v_rel / (2 * 6 m/s^2)): it brakes at
#: 6 m/s^2 from 0.25 s after the cutter is on its lane.
CUT_IN_REFERENCE_DELAY_S = 0.25
CUT_IN_REFERENCE_DECEL = 6.0
#: What each objective is measured in, where no collision happened.
UNITS = {"gap": "m", "ttc": "s", "rss": "m", "string": ""}


def first_impact(summary: Mapping, ours=None) -> dict | None:
    """The first collision event with a controlled vehicle (``ours(vehicle_id)``; default: any), or None."""
    for event in summary.get("collision_events") or ():
        if ours is None or ours(event.get("collider", "")) or ours(event.get("victim", "")):
            return event
    return None


def impact_speed(event: Mapping) -> float:
    """The closing speed [m/s] of a collision event: |collider's speed - victim's|; NaN where not recorded."""
    a, b = event.get("collider_speed"), event.get("victim_speed")
    if a is None or b is None:
        return math.nan
    return abs(float(a) - float(b))


def _number(v) -> float:
    return math.nan if v is None else float(v)


def string_ratio(summary: Mapping, platoon: str | None = None) -> float:
    """The largest ratio of string stability's peaks of one platoon (default: the largest of all); NaN: none."""
    strings = summary.get("string_stability") or {}
    values = [_number((s or {}).get("max_ratio")) for k, s in strings.items() if platoon is None or k == platoon]
    values = [v for v in values if not math.isnan(v)]
    return max(values) if values else math.nan


def robustness(summary: Mapping, objective: str = "gap", ours=None) -> float:
    """The signed robustness of a finished run (module docstring); NaN where the run measured nothing.

    ``ours(vehicle_id)`` says which collisions count (default: those with a platoon vehicle, as
    ``platoon_collisions`` counts them, else any).
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}: one of {', '.join(OBJECTIVES)}")
    safety = summary.get("safety") or {}
    collided = (summary.get("platoon_collisions") or 0) > 0 if ours is None else first_impact(summary, ours)
    hit = first_impact(summary, ours) if collided else None
    harm = -impact_speed(hit) if hit is not None else math.nan
    if objective == "string":
        return 1.0 - string_ratio(summary)
    measure = {"gap": "gap_min_m", "ttc": "ttc_min_s", "rss": "rss_margin_min_m"}[objective]
    value = _number(safety.get(measure))
    if objective == "ttc" and math.isnan(value) and not collided:
        value = math.inf   # nobody ever closed in
    if not collided:
        return value
    if math.isnan(harm) or harm > -MIN_HARM_MPS:
        harm = -MIN_HARM_MPS
    return min(value, harm) if objective == "rss" and not math.isnan(value) else harm


def cut_in_reference_impact(gap_m: float, closing_mps: float, delay_s: float = CUT_IN_REFERENCE_DELAY_S,
                            decel: float = CUT_IN_REFERENCE_DECEL) -> float:
    """The impact speed [m/s] of the cut-in's reference driver (0: it avoids the collision).

    From the moment the cutter is on its lane, ``gap_m`` [m] ahead and ``closing_mps`` [m/s] slower, the
    reference keeps its speed for ``delay_s``, then brakes at ``decel`` [m/s^2] (the cutter keeps its speed).
    It avoids a collision iff ``gap >= closing * delay + closing^2 / (2 decel)``, a TTC at the entry of at least
    ``delay + closing / (2 decel)``.
    """
    c = max(float(closing_mps), 0.0)
    left = float(gap_m) - c * delay_s   # the gap when it starts braking
    if left <= 0:
        return c
    return math.sqrt(max(c * c - 2.0 * decel * left, 0.0))

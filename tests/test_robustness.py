"""The signed robustness a falsifier minimises and the battery reports, from summary entries worked by hand."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_platoon.analysis import safety as sf
from sumo_platoon.analysis.robustness import (MIN_HARM_MPS, cut_in_reference_impact, impact_speed, robustness,
                                              string_ratio)

SAFE = {"platoon_collisions": 0, "collision_events": [],
        "safety": {"gap_min_m": 3.5, "ttc_min_s": 2.25, "rss_margin_min_m": -4.0},
        "string_stability": {"a": {"max_ratio": 0.8}, "b": {"max_ratio": 1.2}}}
HIT = {"platoon_collisions": 1,
       "collision_events": [{"collider": "bg", "victim": "other", "collider_speed": 30.0, "victim_speed": 0.0},
                            {"collider": "platoon.2", "victim": "platoon.1", "collider_speed": 9.5,
                             "victim_speed": 2.0}],
       "safety": {"gap_min_m": 0.4, "ttc_min_s": 0.05, "rss_margin_min_m": -3.0}}


def test_without_a_collision_each_objective_is_its_measure():
    assert robustness(SAFE, "gap") == 3.5 and robustness(SAFE, "ttc") == 2.25
    assert robustness(SAFE, "rss") == -4.0   # below RSS's distance without touching anybody
    assert robustness(SAFE, "string") == pytest.approx(1.0 - 1.2)   # the worse platoon decides
    assert string_ratio(SAFE, "a") == 0.8
    nobody_closed = {"safety": {"gap_min_m": 9.0, "ttc_min_s": None}, "platoon_collisions": 0}
    assert robustness(nobody_closed, "ttc") == math.inf


def test_a_collision_is_minus_its_impact_speed():
    # the first event with a platoon vehicle: 9.5 - 2.0 = 7.5 m/s (the background's 30 m/s is not ours)
    ours = lambda vid: vid.startswith("platoon.")   # noqa: E731
    assert robustness(HIT, "gap", ours) == -7.5 and robustness(HIT, "ttc", ours) == -7.5
    assert robustness(HIT, "rss", ours) == -7.5   # the lower of -3 m and -7.5
    assert impact_speed(HIT["collision_events"][1]) == 7.5
    touch = HIT | {"collision_events": [{"collider": "platoon.2", "victim": "platoon.1", "collider_speed": 3.0,
                                        "victim_speed": 3.0}]}
    assert robustness(touch, "gap", ours) == -MIN_HARM_MPS   # a touch at equal speeds is still below 0
    with pytest.raises(ValueError):
        robustness(SAFE, "speed")


def test_the_cut_in_reference_brakes_at_6_after_a_quarter_second():
    # closing at 5.56 m/s: 1.39 m before braking, then 5.56^2 / 12 = 2.576 m: avoided from 3.966 m on
    c = 5.56
    assert cut_in_reference_impact(0.25 * c + c * c / 12 + 1e-9, c) == 0.0
    # 2 m: 2 - 1.39 = 0.61 m of braking: sqrt(5.56^2 - 12 * 0.61)
    assert cut_in_reference_impact(2.0, c) == pytest.approx(math.sqrt(c * c - 12 * (2.0 - 0.25 * c)))
    assert cut_in_reference_impact(1.0, c) == c   # hit before it brakes
    # the regulation's TTC table at 20 km/h: 0.71 s (rounded) is the threshold
    v = 20 / 3.6
    assert cut_in_reference_impact(0.72 * v * v / v, v) == 0.0 and cut_in_reference_impact(0.70 * v, v) > 0


def test_string_stability_at_one_frequency_is_the_amplitude_ratio():
    t = np.arange(0.0, 20.0, 0.1)
    amplitudes = [2.0, 1.8, 1.9, 1.5]   # vehicle 3 grows 1.9 / 1.8 = 1.056 over vehicle 2
    speeds = [25 + a * np.sin(2 * np.pi * 0.2 * t) for a in amplitudes]
    measured = [sf.speed_amplitudes(t, v, (5.0, 20.0)) for v in speeds]
    np.testing.assert_allclose(measured, amplitudes, rtol=3e-3)   # sampled every 0.1 s: the peaks are missed a little
    r = sf.oscillation_string_stability(measured)
    assert r.verdict == sf.STRING_UNSTABLE and r.max_ratio == pytest.approx(1.9 / 1.8, rel=1e-3) and r.pairs == 3
    assert sf.oscillation_string_stability([2.0, 1.5, 1.0]).verdict == sf.STRING_STABLE
    assert sf.oscillation_string_stability([0.01, 0.5]).verdict == sf.NO_DISTURBANCE   # below the floor

"""The passage headway on Gamma* and the predictions at detectors (pure, no SUMO)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_platoon.analysis import passage
from sumo_platoon.analysis.passage import linear_ramp_headway, passage_headway, predict_detector
from sumo_platoon.control.profile import SpeedProfile

# v_d of scenarios/workzone.toml as its profile.csv writes it: 20 m/s, a 500 m drop to 10 m/s, a 2500 m zone,
# a 500 m rise back to 20 m/s.
KX = [0.0, 2500.1, 3000.1, 5500.1, 6000.1, 7500.2]
KV = [20.0, 20.0, 10.0, 10.0, 20.0, 20.0]
WORKZONE = SpeedProfile(KX, KV)


def profile(kx, kv):
    return SpeedProfile(np.asarray(kx, float), np.asarray(kv, float))


def integrate_passage(l, kx, kv, T, dt=1e-3):
    """h(l) by integrating X' = v_d(X) with RK4 from X = l until X = l + T v_d(l) (linear interpolation)."""
    def f(x):
        return float(np.interp(x, kx, kv))

    target = l + T * f(l)
    t, x = 0.0, float(l)
    while True:
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        nxt = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if nxt >= target:
            return t + dt * (target - x) / (nxt - x)
        t, x = t + dt, nxt


# --- the passage headway ---------------------------------------------------------------------
def test_linear_ramp_closed_form():
    # -ln(0.98)/0.02 = 0.020202707317519466/0.02
    assert linear_ramp_headway(0.02, 1.0) == pytest.approx(1.0101353658759733, rel=1e-14)
    # rise: ln(1.02)/0.02 = 0.0198026272961797/0.02
    assert linear_ramp_headway(-0.02, 1.0) == pytest.approx(0.990131364808985, rel=1e-13)
    assert linear_ramp_headway(0.0, 1.5) == 1.5
    assert linear_ramp_headway(1e-300, 1.0) == 1.0            # a slope too small for the log: the series
    # T = 1.5 s, 30 -> 15 m/s over 500 m: M = 0.03, -ln(0.955)/0.03 = 0.0460439385/0.03
    assert linear_ramp_headway(0.03, 1.5) == pytest.approx(1.5347979, rel=1e-7)


def test_linear_ramp_refuses_mt_of_one():
    with pytest.raises(ValueError, match="not below 1"):
        linear_ramp_headway(1.0, 1.0)


def test_on_the_paper_ramp_the_passage_headway_is_the_closed_form():
    # the middle of each ramp: the follower's spacing (15 m) stays on the ramp
    assert passage_headway(WORKZONE, 2750.1, 1.0) == pytest.approx(linear_ramp_headway(0.02, 1.0), rel=1e-12)
    assert passage_headway(WORKZONE, 5750.1, 1.0) == pytest.approx(linear_ramp_headway(-0.02, 1.0), rel=1e-12)


def test_the_closed_form_does_not_depend_on_the_speed():
    # slope 0.02 1/s from 30 m/s and from 12 m/s: the same h
    for v0 in (30.0, 12.0):
        kx = [0.0, 100.0, 100.0 + v0 / 2 / 0.02]
        kv = [v0, v0, v0 / 2]
        assert passage_headway(profile(kx, kv), 100.0 + 0.1 * v0 / 0.02, 1.0) == \
            pytest.approx(1.0101353658759733, rel=1e-12)


def test_flat_stretches_give_t():
    for l in (-500.0, 0.0, 1000.0, 2480.0, 4250.0, 6750.0, 9000.0):
        assert passage_headway(WORKZONE, l, 1.0) == pytest.approx(1.0, rel=1e-14)
    assert passage_headway(SpeedProfile.constant(25.0), 100.0, 1.5) == pytest.approx(1.5, rel=1e-14)


def test_the_standstill_policy_adds_its_offset():
    # c = L + s0 = 7 m on a flat 20 m/s: h = (7 + 1.5 * 20) / 20 = 1.85 s, q = v/(c + T v) as control.theorem says
    flat = SpeedProfile.constant(20.0)
    assert passage_headway(flat, 500.0, 1.5, offset=7.0) == pytest.approx(1.85, rel=1e-14)
    p = predict_detector(flat, 500.0, 500.0, 1.5, offset=7.0)
    assert p.flow == pytest.approx(p.paper_flow) and p.flow == pytest.approx(3600 / 1.85)


def test_across_a_kink_by_hand():
    # l = 2490.1 m: 10 m of flat at 20 m/s (0.5 s), then 10 m of the ramp from 20 to 19.8 m/s,
    # 10 * ln(20/19.8) / 0.2 = 50 * 0.010050335853501 s
    assert passage_headway(WORKZONE, 2490.1, 1.0) == pytest.approx(0.5 + 50 * math.log(20 / 19.8), rel=1e-12)
    # l = 2995.1 m (10.1 m/s): 5 m of ramp from 10.1 to 10 m/s, then 5.1 m at 10 m/s
    assert passage_headway(WORKZONE, 2995.1, 1.0) == pytest.approx(50 * math.log(1.01) + 0.51, rel=1e-12)


def test_passage_headway_against_a_numerical_integration():
    places = np.array([1000.0, 2485.0, 2495.0, 2600.0, 2990.0, 2999.0, 3004.0, 5495.0, 5800.0, 5990.0, 6010.0])
    exact = passage_headway(WORKZONE, places, 1.0)
    for l, h in zip(places, exact):
        assert h == pytest.approx(integrate_passage(l, KX, KV, 1.0), abs=2e-6)


@settings(max_examples=60, deadline=None)
@given(v0=st.floats(5.0, 40.0), mt=st.floats(-0.3, 0.3), T=st.floats(0.3, 2.5))
def test_any_linear_ramp_gives_the_closed_form(v0, mt, T):
    m = mt / T                       # slope of the drop, 1/s
    length = 5 * T * v0 + 10.0       # long enough that the spacing stays on the ramp
    v1 = v0 - m * length
    if v1 <= 0.5:
        return
    l = 0.1 * length
    assert passage_headway(profile([0.0, length], [v0, v1]), l, T) == pytest.approx(linear_ramp_headway(m, T),
                                                                                     rel=1e-9)


def test_travel_time_over_the_ramp():
    # 500 m from 20 to 10 m/s: 500 * ln 2 / 10
    assert passage.travel_time(WORKZONE, 2500.1, 3000.1) == pytest.approx(50 * math.log(2), rel=1e-12)
    assert passage.travel_time(WORKZONE, 0.0, 2500.1) == pytest.approx(125.005, rel=1e-12)
    assert passage.travel_time(WORKZONE, -100.0, 0.0) == pytest.approx(5.0, rel=1e-12)   # constant before the knots


def test_profile_shape():
    assert passage.ramps(WORKZONE) == [(2500.1, 3000.1, 20.0, 10.0), (5500.1, 6000.1, 10.0, 20.0)]
    np.testing.assert_allclose(passage.kinks(WORKZONE), [2500.1, 3000.1, 5500.1, 6000.1])
    # profile.csv rounding: 10.000000000000005 at one end of the zone is still a flat zone
    kv = [20.0, 20.0, 10.000000000000005, 10.0, 20.0, 20.0]
    assert len(passage.ramps(profile(KX, kv))) == 2
    # a profile that starts on a ramp: its first knot is a kink too (constant before it)
    np.testing.assert_allclose(passage.kinks(profile([0.0, 100.0], [20.0, 18.0])), [0.0, 100.0])


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError, match="positive"):
        passage_headway(profile([0.0, 10.0], [10.0, 0.0]), 0.0, 1.0)


# --- predictions at detectors --------------------------------------------------------------------
def test_loop_prediction_on_the_ramp():
    p = predict_detector(WORKZONE, 2750.1, 2750.1, 1.0)
    h = 1.0101353658759733
    assert p.flow == pytest.approx(3600 / h) and p.flow == pytest.approx(3563.88, abs=0.01)
    assert p.density == pytest.approx(1000 / (h * 15.0)) and p.density == pytest.approx(65.998, abs=1e-3)
    assert (p.paper_flow, p.paper_density) == (3600.0, pytest.approx(1000 / 15))
    assert p.sloped and math.isnan(p.kink)
    # Wardrop at the place: q = k v_d
    assert p.flow == pytest.approx(p.density * 15.0 * 3.6)


def test_area_prediction_on_a_flat_zone_is_the_papers():
    p = predict_detector(WORKZONE, 4200.1, 4300.1, 1.0)
    assert p.flow == pytest.approx(3600.0) and p.density == pytest.approx(100.0)
    assert not p.sloped


def test_area_detector_ending_at_a_kink_sees_it():
    # e2_upstream of scenario 1 ends where the ramp starts: its last spacings reach onto the ramp
    p = predict_detector(WORKZONE, 2300.1, 2500.1, 1.0)
    assert p.sloped and p.kink == pytest.approx(2500.1)
    assert p.density == pytest.approx(49.983, abs=1e-3)   # slightly below 50: the spacing ahead is driven slower


def test_a_moving_v_d_is_combined_as_one_over_the_mean_headway():
    a = predict_detector(WORKZONE, 2750.1, 2750.1, 1.0)
    b = predict_detector(SpeedProfile.constant(20.0), 2750.1, 2750.1, 1.0)
    both = passage.combine([a, b])
    assert both.flow == pytest.approx(3600 / (0.5 * (3600 / a.flow + 1.0)))
    assert both.density == pytest.approx(0.5 * (a.density + b.density)) and both.sloped

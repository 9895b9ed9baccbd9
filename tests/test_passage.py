"""The passage headway on Gamma*, the predictions at detectors and the verdicts (pure, no SUMO)."""
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_platoon import passage
from sumo_platoon.passage import (FAILS, HOLDS, NO_DATA, NOT_MET, NOT_REACHED, PREDICTED, detector_verdict,
                                  linear_ramp_headway, passage_headway, predict_detector, theorem_verdicts)

# v_d of scenarios/workzone.toml as its profile.csv writes it: 20 m/s, a 500 m drop to 10 m/s, a 2500 m zone,
# a 500 m rise back to 20 m/s.
KX = [0.0, 2500.1, 3000.1, 5500.1, 6000.1, 7500.2]
KV = [20.0, 20.0, 10.0, 10.0, 20.0, 20.0]
DOCS = Path(__file__).parents[1] / "docs" / "verdicts.md"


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
    assert passage_headway(2750.1, KX, KV, 1.0) == pytest.approx(linear_ramp_headway(0.02, 1.0), rel=1e-12)
    assert passage_headway(5750.1, KX, KV, 1.0) == pytest.approx(linear_ramp_headway(-0.02, 1.0), rel=1e-12)


def test_the_closed_form_does_not_depend_on_the_speed():
    # slope 0.02 1/s from 30 m/s and from 12 m/s: the same h
    for v0 in (30.0, 12.0):
        kx = [0.0, 100.0, 100.0 + v0 / 2 / 0.02]
        kv = [v0, v0, v0 / 2]
        assert passage_headway(100.0 + 0.1 * v0 / 0.02, kx, kv, 1.0) == pytest.approx(1.0101353658759733, rel=1e-12)


def test_flat_stretches_give_t():
    for l in (-500.0, 0.0, 1000.0, 2480.0, 4250.0, 6750.0, 9000.0):
        assert passage_headway(l, KX, KV, 1.0) == pytest.approx(1.0, rel=1e-14)
    assert passage_headway(100.0, [0.0], [25.0], 1.5) == pytest.approx(1.5, rel=1e-14)


def test_across_a_kink_by_hand():
    # l = 2490.1 m: 10 m of flat at 20 m/s (0.5 s), then 10 m of the ramp from 20 to 19.8 m/s,
    # 10 * ln(20/19.8) / 0.2 = 50 * 0.010050335853501 s
    assert passage_headway(2490.1, KX, KV, 1.0) == pytest.approx(0.5 + 50 * math.log(20 / 19.8), rel=1e-12)
    # l = 2995.1 m (10.1 m/s): 5 m of ramp from 10.1 to 10 m/s, then 5.1 m at 10 m/s
    assert passage_headway(2995.1, KX, KV, 1.0) == pytest.approx(50 * math.log(1.01) + 0.51, rel=1e-12)


def test_passage_headway_against_a_numerical_integration():
    places = np.array([1000.0, 2485.0, 2495.0, 2600.0, 2990.0, 2999.0, 3004.0, 5495.0, 5800.0, 5990.0, 6010.0])
    exact = passage_headway(places, KX, KV, 1.0)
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
    kx, kv = [0.0, length], [v0, v1]
    l = 0.1 * length
    assert passage_headway(l, kx, kv, T) == pytest.approx(linear_ramp_headway(m, T), rel=1e-9)


def test_travel_time_over_the_ramp():
    # 500 m from 20 to 10 m/s: 500 * ln 2 / 10
    assert passage.travel_time(2500.1, 3000.1, KX, KV) == pytest.approx(50 * math.log(2), rel=1e-12)
    assert passage.travel_time(0.0, 2500.1, KX, KV) == pytest.approx(125.005, rel=1e-12)


def test_profile_shape():
    assert passage.ramps(KX, KV) == [(2500.1, 3000.1, 20.0, 10.0), (5500.1, 6000.1, 10.0, 20.0)]
    np.testing.assert_allclose(passage.kinks(KX, KV), [2500.1, 3000.1, 5500.1, 6000.1])
    assert passage.work_zones(KX, KV) == [(3000.1, 5500.1)]
    # profile.csv rounding: 10.000000000000005 at one end of the zone is still a flat zone
    kv = [20.0, 20.0, 10.000000000000005, 10.0, 20.0, 20.0]
    assert len(passage.ramps(KX, kv)) == 2


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError, match="positive"):
        passage_headway(0.0, [0.0, 10.0], [10.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="sorted"):
        passage_headway(0.0, [10.0, 0.0], [10.0, 10.0], 1.0)


# --- predictions at detectors --------------------------------------------------------------------
def test_loop_prediction_on_the_ramp():
    p = predict_detector("E1", 2750.1, 2750.1, KX, KV, 1.0)
    h = 1.0101353658759733
    assert p.flow == pytest.approx(3600 / h) and p.flow == pytest.approx(3563.88, abs=0.01)
    assert p.density == pytest.approx(1000 / (h * 15.0)) and p.density == pytest.approx(65.998, abs=1e-3)
    assert (p.paper_flow, p.paper_density) == (3600.0, pytest.approx(1000 / 15))
    assert p.sloped and math.isnan(p.kink)
    # Wardrop at the place: q = k v_d
    assert p.flow == pytest.approx(p.density * 15.0 * 3.6)


def test_area_prediction_on_a_flat_zone_is_the_papers():
    p = predict_detector("E2", 4200.1, 4300.1, KX, KV, 1.0)
    assert p.flow == pytest.approx(3600.0) and p.density == pytest.approx(100.0)
    assert not p.sloped


def test_area_detector_ending_at_a_kink_sees_it():
    # e2_upstream of scenario 1 ends where the ramp starts: its last spacings reach onto the ramp
    p = predict_detector("E2", 2300.1, 2500.1, KX, KV, 1.0)
    assert p.sloped and p.kink == pytest.approx(2500.1)
    assert p.density == pytest.approx(49.983, abs=1e-3)   # slightly below 50: the spacing ahead is driven slower


def test_vehicles_expected():
    assert passage.vehicles_expected(2450.55, [2400.0 - 20 * i for i in range(100)]) == 100
    assert passage.vehicles_expected(2390.0, [2400.0, 2380.0, 2360.0]) == 2


# --- verdicts --------------------------------------------------------------------------------------
RAMP = predict_detector("E1", 2750.1, 2750.1, KX, KV, 1.0)
ZONE = predict_detector("E1", 4250.1, 4250.1, KX, KV, 1.0)


def test_scenario_1_ramp_loop_holds_against_gamma():
    # measured 3593.90 veh/h: +0.84 % from 3563.88, -0.17 % from 3600
    v = detector_verdict("E1", 3593.9045, RAMP, 0.01, 100, 100, True, 450.0)
    assert v.state == HOLDS and v.reason == "q within 1 % of Gamma* (+0.84 %; 1/T: -0.17 %)"


def test_ten_vehicles_on_the_ramp_hold_where_one_over_t_failed():
    # tests/data/short.toml (the same ramp, 10 vehicles): 3563.2 veh/h, -1.02 % from 1/T
    assert detector_verdict("E1", 3563.2, RAMP, 0.01, 10, 10, True, 90.0).state == HOLDS


def test_between_gamma_and_one_over_t_is_predicted():
    # T = 1.5 s, 30 -> 15 m/s over 500 m, 20 vehicles: 2371.9 veh/h, +1.12 % from 2345.59, -1.17 % from 2400
    kx, kv = [0.0, 2500.1, 3000.1, 5500.1], [30.0, 30.0, 15.0, 15.0]
    p = predict_detector("E1", 2750.1, 2750.1, kx, kv, 1.5)
    assert p.flow == pytest.approx(3600 / 1.5347979, rel=1e-6)
    v = detector_verdict("E1", 2371.9, p, 0.01, 20, 20, True, 450.0)
    assert v.state == PREDICTED and v.anchor == "ramp-flow" and "+1.12 %" in v.reason


def test_near_a_kink_the_reason_is_lemma_1():
    # 5 m before the ramp: the vehicle ahead is 15 m onto it, h = 0.25 + 15 ln(20/19.7)/0.3 = 1.00557 s
    p = predict_detector("E1", 2495.1, 2495.1, KX, KV, 1.0)
    assert p.kink == pytest.approx(2500.1) and p.flow == pytest.approx(3600 / (0.25 + 50 * math.log(20 / 19.7)))
    # 1.07 % above Gamma*'s 3579.7, 0.5 % above 1/T: between the two
    v = detector_verdict("E1", 3618.0, p, 0.01, 100, 100, True, 450.0)
    assert v.state == PREDICTED and v.anchor == "kink"
    assert detector_verdict("E1", 3650.0, p, 0.01, 100, 100, True, 450.0).state == FAILS


def test_outside_the_band_fails():
    assert detector_verdict("E1", 3400.0, RAMP, 0.01, 100, 100, True, 450.0).state == FAILS
    v = detector_verdict("E1", 3650.0, ZONE, 0.01, 100, 100, True, 450.0)
    assert v.state == FAILS and "+1.39 %" in v.reason
    # on a flat stretch there is no band: 1.2 % off fails
    assert detector_verdict("E1", 3600 * 1.012, ZONE, 0.01, 100, 100, True, 450.0).state == FAILS


def test_detectors_not_passed_completely_are_not_reached():
    v = detector_verdict("E1", float("nan"), ZONE, 0.01, 0, 100, True, 60.0)
    assert v.state == NOT_REACHED and "no platoon vehicle" in v.reason and "60 s" in v.reason
    v = detector_verdict("E1", 3600.0, ZONE, 0.01, 58, 100, True, 60.0)
    assert v.state == NOT_REACHED and "58 of 100" in v.reason
    area = predict_detector("E2", 4200.1, 4300.1, KX, KV, 1.0)
    assert detector_verdict("E2", 100.0, area, 0.02, 54, None, False, 60.0).state == NOT_REACHED
    assert detector_verdict("E2", float("nan"), area, 0.02, 0, None, False, 60.0).state == NOT_REACHED
    assert detector_verdict("E2", 100.5, area, 0.02, 87, None, True, 450.0).state == HOLDS


# --- the theorem table -------------------------------------------------------------------------------
SCENARIO_1 = {  # summary.json's theorem of scenarios/workzone.toml
    "time_headway": 1.0, "lipschitz": 0.02, "v_inf": 10.0, "v_sup": 20.0, "distance": 0.0,
    "noncollision_bound": 1.6666666666666667, "max_delta0": 0.0, "delta_bound": 5.0, "spacing_floor": 10.0,
    "control_bound": 40.0, "spacing_offset": 0.0, "contact_floor": 5.0, "warnings": [], "notes": [],
    "observed": {"max_abs_accel": 0.685, "control_bound": 40.0, "min_spacing": 9.97376640129687,
                 "spacing_floor": 10.0, "collisions": 0, "max_delta": 0.24918500042056024, "max_delta0": 0.0,
                 "delta_grew": True}}


def _states(rows):
    return {q.split(" (")[0].split(" <")[0].split(" >")[0]: v.state for q, _, _, v in rows}


def test_scenario_1_theorem_table():
    rows = theorem_verdicts(SCENARIO_1, has_kinks=True)
    states = [v.state for _, _, _, v in rows]
    assert states == [HOLDS, HOLDS, HOLDS, HOLDS, PREDICTED, PREDICTED, HOLDS, HOLDS]
    floor_reason = rows[5][3].reason
    assert "9.502" in floor_reason    # 10 - (1 + 1) * 0.249185
    assert rows[4][3].anchor == "kink"


def test_delta_growing_without_kinks_fails():
    rows = theorem_verdicts(SCENARIO_1, has_kinks=False)
    assert rows[4][3].state == FAILS


def test_theorem_table_without_trajectories_and_beyond_the_bound():
    th = dict(SCENARIO_1, distance=9.95, max_delta0=10.0, spacing_floor=-10.0,
              observed={"max_abs_accel": 10.0, "min_spacing": 9.97, "collisions": 0})
    rows = theorem_verdicts(th, has_kinks=True)
    states = [v.state for _, _, _, v in rows]
    assert states[2] == NOT_MET and states[3] == NOT_MET and states[4] == NO_DATA
    assert "none was guaranteed" in rows[-1][3].reason


# --- the docs the reasons link to ----------------------------------------------------------------
def test_every_anchor_has_a_docs_section_and_a_page_text():
    from sumo_platoon.report import EXPLANATIONS

    headings = set(re.findall(r"^## (.+)$", DOCS.read_text(encoding="utf-8"), flags=re.M))
    for anchor, heading in passage.ANCHORS.items():
        assert heading in headings, heading
        assert EXPLANATIONS[anchor]

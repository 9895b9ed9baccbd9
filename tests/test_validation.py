"""The steady-state prediction and the measurement rules, as pure functions (no SUMO)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_platoon.sumo.readouts.detectors import Detector
from sumo_platoon.analysis.passage import linear_ramp_headway
from sumo_platoon.analysis.validation import PlatoonAtStart, VdHistory, area_window, headway_flow, validate_detectors
from sumo_platoon.control.profile import SpeedProfile
from sumo_platoon.control.theorem import steady_density, steady_flow
from sumo_platoon.sumo.prepare.command import merge_list_options


def test_paper_policy_gives_q_1_over_T_and_k_1_over_T_vd():
    v = np.array([10.0, 15.0, 20.0])
    np.testing.assert_allclose(steady_flow(v, 1.0) * 3600, 3600.0)
    np.testing.assert_allclose(steady_density(v, 1.0) * 1000, [100.0, 1000 / 15, 50.0])
    np.testing.assert_allclose(steady_flow(v, 2.0) * 3600, 1800.0)
    assert steady_flow(0.0, 1.0) == pytest.approx(1.0)  # the limit at standstill


@given(v=st.floats(0.5, 40), T=st.floats(0.3, 3), s0=st.floats(0, 5), L=st.floats(1, 20))
def test_bumper_policy_is_v_over_s0_plus_L_plus_Tv_and_obeys_wardrop(v, T, s0, L):
    q = steady_flow(v, T, s0 + L)   # the standstill policy: offset = length + s0
    k = steady_density(v, T, s0 + L)
    assert q == pytest.approx(v / (s0 + L + T * v))
    assert q == pytest.approx(k * v)
    assert q < 1.0 / T


def test_headway_flow_counts_headways_not_vehicles():
    t = 5.0 + np.arange(100) * 1.0
    assert headway_flow(t) == pytest.approx(1.0)  # 100 vehicles over 99 s: 99 headways
    assert np.isnan(headway_flow([3.0]))


def test_ramp_headway_matches_the_target_curve_integrated():
    # x' = v_d(x) on v_d = 20 - M x; the follower is T*v_d(x) behind: time to cover that gap
    M, T = 0.02, 1.0
    h = linear_ramp_headway(M, T)
    xs = np.linspace(0.0, T * 20.0, 200001)
    travel = np.trapezoid(1.0 / (20.0 - M * xs), xs)
    assert h == pytest.approx(travel, rel=1e-6)
    assert h == pytest.approx(T * (1 + M * T / 2), rel=1e-3)
    assert linear_ramp_headway(0.0, T) == T


def test_area_window_rules():
    assert area_window(10.0, 50.0, 0.1, 100.0, False, False) == (10.0, 50.0)
    assert area_window(np.nan, 50.0, 0.1, 100.0, True, False) == (0.1, 50.0)   # leader started past it
    assert area_window(10.0, np.nan, 0.1, 100.0, False, False) == (10.0, 100.0)  # run ended first
    assert np.isnan(area_window(10.0, 50.0, 0.1, 100.0, False, True)[0])    # never wholly covered
    assert np.isnan(area_window(np.nan, np.nan, 0.1, 100.0, False, False)[0])  # leader never got there


def _stream(n=20, T=1.0, v=20.0, x_loop=500.0, t0=10.0):
    """Passages of a perfect platoon at a loop and intervals of an E2 fully inside it."""
    ids = [f"p.{i + 1}" for i in range(n)]
    passages = pd.DataFrame({"detector": "l.i", "vehicle": ids, "enter": t0 + T * np.arange(n),
                             "leave": t0 + T * np.arange(n) + 5.0 / v, "speed": v, "length": 5.0})
    intervals = pd.DataFrame({"detector": "l", "kind": "E1", "x": x_loop, "x_end": x_loop,
                              "begin": np.arange(0, 40, 10.0), "end": np.arange(10, 50, 10.0),
                              "vehicles": [0, 10, 10, 0], "flow": [0, 3600, 3600, 0], "density": np.nan,
                              "speed": v, "occupancy": 0.0, "mean_vehicles": np.nan})
    return ids, passages, intervals


def test_validate_detectors_on_a_perfect_stream():
    ids, passages, intervals = _stream()
    det = Detector("l", "E1", "upstream", 500.0, 500.0, "a_0", 500.0, 500.0, 10.0)
    flat = SpeedProfile.constant(20.0)
    table = validate_detectors([det], passages, intervals, PlatoonAtStart(flat, ids, 480.0 - 20.0 * np.arange(20),
                                                                          1.0, 5.0), 0.1, 100.0, 0.01, 0.02)
    r = table.row(0)
    assert r["flow"] == pytest.approx(3600.0) and r["flow_target"] == pytest.approx(3600.0)
    assert r["density"] == pytest.approx(50.0) and r["density_target"] == pytest.approx(50.0)
    assert r["flow_intervals"] == pytest.approx(3600.0)
    assert r["samples"] == 20 and r["expected"] == 20 and bool(r["complete"])
    assert r["verdict"] == "holds" and bool(r["passed"]) and r["docs"] == "docs/verdicts.md#holds"
    # a user window keeps the passages inside it
    det.window = [12.0, 15.0]
    r = validate_detectors([det], passages, intervals, PlatoonAtStart(flat, ids, 480.0 - 20.0 * np.arange(20), 1.0, 5.0),
                           0.1, 100.0, 0.01, 0.02).row(0)
    assert r["samples"] == 4 and r["flow"] == pytest.approx(3600.0) and r["verdict"] == "holds"


def test_a_platoon_cut_short_by_the_run_end_is_not_reached():
    ids, passages, intervals = _stream()
    det = Detector("l", "E1", "upstream", 500.0, 500.0, "a_0", 500.0, 500.0, 10.0)
    # 25 vehicles started behind the loop, 20 passed before the run ended
    start = PlatoonAtStart(SpeedProfile.constant(20.0), ids + ["p.21", "p.22"], 480.0 - 20.0 * np.arange(22), 1.0, 5.0)
    r = validate_detectors([det], passages, intervals, start, 0.1, 60.0, 0.01, 0.02).row(0)
    assert r["expected"] == 22 and not r["complete"] and r["verdict"] == "not reached" and not r["passed"]
    assert r["reason"] == "20 of 22 platoon vehicles passed it before the run ended at 60 s"


def test_a_moving_v_d_is_predicted_at_each_passage():
    # v_d is 20 m/s, and 10 m/s everywhere from t = 20 s on: the passages at 10..19 s see 20 m/s,
    # those at 20..29 s 10 m/s; a flat profile at each time, so Gamma* and the paper agree
    ids, passages, intervals = _stream()
    det = Detector("l", "E1", "upstream", 500.0, 500.0, "a_0", 500.0, 500.0, 10.0)
    history = VdHistory(SpeedProfile.constant(20.0), [(20.0, SpeedProfile.constant(10.0))])
    assert history.profile_at(25.0)(np.array([0.0, 1e4])).tolist() == [10.0, 10.0]
    start = PlatoonAtStart(SpeedProfile.constant(20.0), ids, 480.0 - 20.0 * np.arange(20), 1.0, 5.0, v_desired_at=history)
    r = validate_detectors([det], passages, intervals, start, 0.1, 100.0, 0.01, 0.02).row(0)
    assert r["flow_target"] == pytest.approx(3600.0) and r["flow_pred"] == pytest.approx(3600.0)
    # densities 50 and 100 veh/km over the 19 passages that close a headway: 9 at 20 m/s, 10 at 10 m/s
    assert r["density_target"] == pytest.approx((9 * 50.0 + 10 * 100.0) / 19)


def test_repeated_additional_files_are_merged():
    cmd = ["sumo", "--additional-files", "a.xml", "--end", "5", "--additional-files", "b.xml", "--precision", "6"]
    assert merge_list_options(cmd) == ["sumo", "--additional-files", "a.xml,b.xml", "--end", "5",
                                       "--precision", "6"]

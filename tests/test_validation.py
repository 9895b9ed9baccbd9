"""The steady-state prediction and the measurement rules, as pure functions (no SUMO)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_platoon.sumo.detectors import Detector
from sumo_platoon.analysis.validation import area_window, headway_flow, ramp_time_headway, validate_detectors
from sumo_platoon.control.theorem import steady_density, steady_flow
from sumo_platoon.sumo.command import merge_list_options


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
    h = ramp_time_headway(M, T)
    xs = np.linspace(0.0, T * 20.0, 200001)
    travel = np.trapezoid(1.0 / (20.0 - M * xs), xs)
    assert h == pytest.approx(travel, rel=1e-6)
    assert h == pytest.approx(T * (1 + M * T / 2), rel=1e-3)
    assert ramp_time_headway(0.0, T) == T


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
    table = validate_detectors([det], passages, intervals, lambda x: np.full_like(np.asarray(x, float), 20.0),
                               ids, 480.0 - 20.0 * np.arange(20), 1.0, 5.0, 0.1, 100.0, 0.01, 0.02)
    r = table.row(0)
    assert r["flow"] == pytest.approx(3600.0)
    assert r["density"] == pytest.approx(50.0)
    assert r["flow_intervals"] == pytest.approx(3600.0)
    assert r["samples"] == 20 and bool(r["passed"])
    # a user window keeps the passages inside it
    det.window = [12.0, 15.0]
    r = validate_detectors([det], passages, intervals, lambda x: np.full_like(np.asarray(x, float), 20.0),
                           ids, 480.0 - 20.0 * np.arange(20), 1.0, 5.0, 0.1, 100.0, 0.01, 0.02).row(0)
    assert r["samples"] == 4 and r["flow"] == pytest.approx(3600.0)


def test_repeated_additional_files_are_merged():
    cmd = ["sumo", "--additional-files", "a.xml", "--end", "5", "--additional-files", "b.xml", "--precision", "6"]
    assert merge_list_options(cmd) == ["sumo", "--additional-files", "a.xml,b.xml", "--end", "5",
                                       "--precision", "6"]

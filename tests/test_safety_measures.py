"""The safety measures as pure functions, on numbers worked by hand (sumo_platoon.analysis.safety)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_platoon.analysis import safety as sf

NAN, INF = math.nan, math.inf
#: RSS's assumptions in the hand-worked cases: rho = 0.5 s, accel 2, brake_min 4, brake_max 8 [m/s^2].
RSS = sf.RssParameters(0.5, 2.0, 4.0, 8.0)


def test_time_gap_is_the_bumper_gap_over_the_speed():
    # 15 m at 20 m/s: 0.75 s; nothing ahead or standing still: inf
    np.testing.assert_allclose(sf.time_gap([15.0, NAN, 3.0], [20.0, 20.0, 0.0]), [0.75, INF, INF])


def test_time_gap_shares_count_every_vehicle_step():
    # time gaps 0.4, 0.6, 0.9 s and one with nothing ahead: below 0.5 s 1 of 4, below 0.8 s 2 of 4
    shares = sf.time_gap_shares([8.0, 12.0, 18.0, NAN], [20.0, 20.0, 20.0, 20.0])
    assert shares == {0.5: 0.25, 0.8: 0.5}


def test_time_to_collision_only_while_closing():
    # 30 m, 25 vs 20 m/s: 30/5 = 6 s; same speed, slower, nothing ahead: inf; closing at contact: 0
    ttc = sf.time_to_collision([30.0, 30.0, 30.0, NAN, 0.0], [25.0, 20.0, 15.0, 25.0, 5.0],
                               [20.0, 20.0, 20.0, NAN, 3.0])
    np.testing.assert_allclose(ttc, [6.0, INF, INF, INF, 0.0])


def test_drac_is_the_closing_speed_squared_over_twice_the_gap():
    # (25 - 20)^2 / (2*10) = 1.25 m/s^2; not closing: 0; closing at gap 0: inf
    d = sf.drac([10.0, 10.0, NAN, 0.0], [25.0, 20.0, 25.0, 5.0], [20.0, 22.0, NAN, 3.0])
    np.testing.assert_allclose(d, [1.25, 0.0, 0.0, INF])


def test_drac_brings_the_follower_to_the_leader_speed_just_at_the_gap():
    # braking at DRAC from v to v_ahead covers (v^2 - va^2)/(2 a); the leader covers va * (v - va)/a meanwhile:
    # the gap closed is (v - va)^2 / (2 a), the whole gap
    gap, v, va = 12.0, 30.0, 18.0
    a = float(sf.drac(gap, v, va))
    t = (v - va) / a
    closed = (v * t - 0.5 * a * t * t) - va * t
    assert closed == pytest.approx(gap)


def test_rss_safe_distance_by_hand():
    # v = 20, v_f = 20, rho = 0.5, a = 2, b_min = 4, b_max = 8:
    # 20*0.5 + 0.5*2*0.25 + (20 + 1)^2/8 - 400/16 = 10 + 0.25 + 55.125 - 25 = 40.375 m
    assert float(RSS.distance(20.0, 20.0)) == pytest.approx(40.375)
    # a fast leader, a slow follower: clipped at 0 (5 + 0.25 + 6^2/8 - 30^2/16 = 9.75 - 56.25 < 0)
    assert float(sf.rss_safe_distance(5.0, 30.0, *RSS)) == 0.0
    # the margin is signed: 30 m of gap is 10.375 m short
    assert float(sf.rss_margin(30.0, 20.0, 20.0, *RSS)) == pytest.approx(-10.375)
    assert math.isnan(float(sf.rss_margin(NAN, 20.0, NAN, *RSS)))


def test_rss_with_equal_braking_and_no_response_time_is_zero_at_equal_speeds():
    # rho = 0 and brake_min = brake_max: v^2/(2b) - v^2/(2b) = 0
    assert float(sf.rss_safe_distance(25.0, 25.0, 0.0, 3.0, 6.0, 6.0)) == pytest.approx(0.0)


def _two_vehicles_three_steps(acc):
    # vehicle 0: gap 10 m at 20 m/s behind 20 m/s (0.5 s, not closing); 8 m closing 4 m/s (TTC 2, DRAC 1);
    #            then nothing ahead
    # vehicle 1: gap 30 m at 10 m/s behind 15 m/s (3 s); 30 m at 20 behind 10 (TTC 3, DRAC 10/6); 30 m at 10 vs 10
    gaps = [[10.0, 30.0], [8.0, 30.0], [NAN, 30.0]]
    v = [[20.0, 10.0], [24.0, 20.0], [20.0, 10.0]]
    va = [[20.0, 15.0], [20.0, 10.0], [NAN, 10.0]]
    headway = [[0.75, 3.5], [0.5, 1.75], [NAN, 3.5]]
    e1 = [[0.1, 0.0], [-0.4, 0.2], [0.3, 0.0]]
    e2 = [[NAN, 1.0], [NAN, -2.0], [NAN, 0.5]]
    for k in range(3):
        acc.update(slice(0, 2), np.array(gaps[k]), np.array(v[k]), np.array(va[k]), np.array(headway[k]), 1.0,
                   np.array(e1[k]), np.array(e2[k]))


def test_the_accumulator_counts_shares_extremes_by_hand():
    acc = sf.SafetyAccumulator(2, RSS, ttc_threshold_s=2.5, step_s=0.1)
    _two_vehicles_three_steps(acc)
    t = acc.vehicle_table()
    # time gaps: vehicle 0: 0.5, 1/3, inf -> below 0.5 s once (1/3), below 0.8 s twice; vehicle 1: 3, 1.5, 3
    np.testing.assert_allclose(t["share_time_gap_below_0_5"], [1 / 3, 0.0])
    np.testing.assert_allclose(t["share_time_gap_below_0_8"], [2 / 3, 0.0])
    np.testing.assert_allclose(t["time_gap_min_s"], [1 / 3, 1.5])
    np.testing.assert_allclose(t["gap_min_m"], [8.0, 30.0])   # the smallest bumper gaps, nothing ahead left out
    # headway below T/2 = 0.5 s: none (0.5 is not below)
    np.testing.assert_allclose(t["share_headway_below_half_t"], [0.0, 0.0])
    # TTC: vehicle 0 closes once (8/4 = 2 s, below 2.5: 0.1 s); vehicle 1 once (30/10 = 3 s)
    np.testing.assert_allclose(t["ttc_min_s"], [2.0, 3.0])
    np.testing.assert_allclose(t["time_ttc_below_s"], [0.1, 0.0])
    np.testing.assert_allclose(t["drac_max_mps2"], [1.0, 100 / 60])
    # RSS: vehicle 0 step 1: d(20, 20) = 40.375 > 10; step 2: d(24, 20) = 12 + 0.25 + 25^2/8 - 25 = 65.375 > 8
    # vehicle 1: d(10, 15) = 5 + 0.25 + 11^2/8 - 225/16 = 6.3125 < 30;
    #            d(20, 10) = 10 + 0.25 + 55.125 - 6.25 = 59.125 > 30; d(10, 10) = 5.25 + 15.125 - 6.25 = 14.125 < 30
    np.testing.assert_allclose(t["share_rss_violation"], [2 / 3, 1 / 3])
    np.testing.assert_allclose(t["rss_margin_min_m"], [8 - 65.375, 30 - 59.125])
    tot = acc.totals()
    assert tot.vehicle_time_s == pytest.approx(0.6)
    assert tot.share_with_leader == pytest.approx(5 / 6) and tot.share_closing == pytest.approx(2 / 6)
    assert tot.ttc_min_s == 2.0 and tot.drac_max_mps2 == pytest.approx(100 / 60)
    assert tot.gap_min_m == 8.0
    assert tot.share_rss_violation == pytest.approx(3 / 6) and tot.rss_margin_min_m == pytest.approx(-57.375)
    # the peaks for string stability
    e1, e2 = acc.peaks()
    np.testing.assert_allclose(e1, [0.4, 0.2])
    np.testing.assert_allclose(e2, [0.0, 2.0])


def test_the_accumulator_takes_any_rows_and_grows():
    acc = sf.SafetyAccumulator(1, RSS, 1.5, 0.1)
    acc.grow(3)
    acc.update(np.array([2, 0]), np.array([5.0, 50.0]), np.array([20.0, 20.0]), np.array([10.0, 20.0]))
    t = acc.vehicle_table()
    # row 2: 5 m closing at 10 m/s: TTC 0.5 s, below 1.5 s for 0.1 s; row 0: same speed, inf; row 1 never seen
    np.testing.assert_allclose(t["ttc_min_s"], [NAN, NAN, 0.5])
    np.testing.assert_allclose(t["time_ttc_below_s"], [0.0, 0.0, 0.1])
    acc.fold()
    assert acc.steps[:3].tolist() == [1, 0, 1]
    assert math.isnan(t["share_time_gap_below_0_8"][1])


def test_a_block_folds_as_step_by_step_whatever_the_rows():
    # the same steps folded one by one and in one block, rows as a slice and as indices in another order
    rng = np.random.default_rng(5)
    steps = [(rng.uniform(-1, 40, 6), rng.uniform(0, 30, 6), rng.uniform(0, 30, 6)) for _ in range(40)]
    for gap, _, va in steps:
        gap[0], va[0] = NAN, NAN
    one, block, shuffled = (sf.SafetyAccumulator(6, RSS, 1.5, 0.1) for _ in range(3))
    order = np.array([3, 1, 5, 0, 2, 4])
    for gap, v, va in steps:
        one.update(slice(0, 6), gap, v, va)
        one.fold()
        block.update(slice(0, 6), gap, v, va)
        shuffled.update(order, gap[order], v[order], va[order])
    a, b, c = one.vehicle_table(), block.vehicle_table(), shuffled.vehicle_table()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
        np.testing.assert_array_equal(a[name], c[name])
    assert one.totals() == block.totals() == shuffled.totals()


def test_the_percentiles_come_from_the_closing_steps_within_the_bin_resolution():
    acc = sf.SafetyAccumulator(1000, RSS, 1.5, 0.1)
    rng = np.random.default_rng(3)
    ttcs = []
    for _ in range(20):
        ttc = rng.uniform(0.5, 20.0, 1000)
        dv = np.full(1000, 2.0)
        gap = ttc * dv
        v = np.full(1000, 20.0)
        v[::2] = 10.0   # half of them are not closing: they do not count in the percentile
        va = v - dv
        va[::2] = 12.0
        acc.update(slice(0, 1000), gap, v, va)
        ttcs.append(ttc[1::2])
    exact = np.percentile(np.concatenate(ttcs), 1.0)
    tot = acc.totals()
    assert tot.ttc_p1_s == pytest.approx(exact, rel=10 ** (1 / sf.BINS_PER_DECADE) - 1)
    assert tot.share_closing == pytest.approx(0.5)


def test_the_verdict_line_reads_like_the_collision_count():
    acc = sf.SafetyAccumulator(2, RSS, 2.5, 0.1)
    _two_vehicles_three_steps(acc)
    line = sf.safety_verdict(0, acc.totals(), sf.STRING_STABLE)
    assert line == ("margin: 0 collisions; 33.3 % of vehicle-time below 0.8 s; min TTC 2.00 s; "
                    "RSS gap violated 50.0 % of the time; string stable")


def test_string_stability_from_peaks():
    # peaks of e2 [m]: leader NaN, then 1.0, 0.8, 0.6: each follower below its predecessor
    stable = sf.string_stability([NAN, 1.0, 0.8, 0.6], [0.5, 0.4, 0.3, 0.2])
    assert stable.verdict == sf.STRING_STABLE
    assert stable.max_ratio_spacing == pytest.approx(0.8) and stable.max_ratio_speed == pytest.approx(0.8)
    # growing by 1.2 per vehicle: unstable, and the log-linear fit finds 1.2
    grow = sf.string_stability([NAN, 1.0, 1.2, 1.44, 1.728], [0.0, 0.0, 0.0, 0.0, 0.0])
    assert grow.verdict == sf.STRING_UNSTABLE
    assert grow.max_ratio == pytest.approx(1.2) and grow.growth_spacing == pytest.approx(1.2)
    assert math.isnan(grow.max_ratio_speed)


def test_string_stability_ignores_the_leader_and_peaks_below_the_noise_floor():
    # the leader's e2 (whatever it holds) never counts; members 2, 3 ahead of a perturbed member 4 are below
    # the floor: the first ratio is member 5 against member 4 (0.9), not 4 against 3
    r = sf.string_stability([99.0, 0.01, 0.01, 2.0, 1.8, 1.5], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], spacing_floor_m=0.05)
    assert r.verdict == sf.STRING_STABLE and r.max_ratio_spacing == pytest.approx(0.9) and r.pairs == 2
    assert sf.string_stability([NAN, 0.01, 0.02], [0.0, 0.01, 0.02]).verdict == sf.NO_DISTURBANCE
    # within the tolerance: 1.005 is not growth; 1.05 is
    assert sf.string_stability([NAN, 1.0, 1.005], [0, 0, 0]).verdict == sf.STRING_STABLE
    assert sf.string_stability([NAN, 1.0, 1.05], [0, 0, 0]).verdict == sf.STRING_UNSTABLE


def test_string_stability_leaves_out_peaks_far_below_the_disturbance():
    # a 10 m perturbation at member 3 (and its follower), then the small peaks every member makes on the ramps
    # of v_d (0.24, 0.25: 2.5 % of the largest, below the relative floor of 10 %): their 1.04 is no growth, and
    # neither is member 3 against member 2 (0.12, where the disturbance enters)
    r = sf.string_stability([NAN, 0.12, 10.0, 10.0, 0.95, 0.5, 0.24, 0.25], [0.0] * 8)
    assert r.verdict == sf.STRING_STABLE and r.max_ratio_spacing == pytest.approx(1.0) and r.pairs == 2
    # with no relative floor the entry into member 3 counts: 10 / 0.12
    assert sf.string_stability([NAN, 0.12, 10.0, 10.0], [0.0] * 4, relative_floor=0.0).verdict == sf.STRING_UNSTABLE


def test_a_group_of_vehicles_weighs_shares_by_steps():
    # vehicle A: 10 steps, 20 % below 0.8 s; vehicle B: 30 steps, 60 %: (2 + 18) / 40 = 50 %
    cols = {"share_time_gap_below_0_5": [0.0, 0.1], "share_time_gap_below_0_8": [0.2, 0.6],
            "share_headway_below_half_t": [0.0, 0.0], "share_rss_violation": [NAN, 1.0],
            "time_gap_min_s": [0.7, 0.4], "ttc_min_s": [NAN, 3.0], "rss_margin_min_m": [NAN, -2.5],
            "time_ttc_below_s": [0.0, 0.3], "drac_max_mps2": [NAN, 1.5]}
    g = sf.group_totals(cols, [10, 30])
    assert g["share_time_gap_below_0_8"] == pytest.approx(0.5)
    assert g["share_time_gap_below_0_5"] == pytest.approx(3 / 40)
    assert g["share_rss_violation"] == pytest.approx(1.0)   # a vehicle with nothing measured does not count
    assert (g["time_gap_min_s"], g["ttc_min_s"], g["rss_margin_min_m"]) == (0.4, 3.0, -2.5)
    assert math.isnan(g["gap_min_m"])   # a table written before the column: no figure
    assert g["time_ttc_below_s"] == pytest.approx(0.3) and g["drac_max_mps2"] == 1.5

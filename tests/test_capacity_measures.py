"""The capacity measures as pure functions, on hand-made series with the arithmetic worked by hand."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_platoon.analysis import capacity as cap

#: 60-s intervals past a one-lane closure: counts, and whether the queue upstream is there.
COUNTS = [20, 22, 24, 25, 24, 23, 20, 21, 22, 20]
QUEUE = [False] * 5 + [True] * 5
BEGIN = [60.0 * k for k in range(10)]
END = [60.0 * (k + 1) for k in range(10)]


def test_flows_are_counts_per_hour():
    # 20 vehicles in 60 s = 1200 veh/h; 25 in 60 s = 1500 veh/h
    q = cap.flows_vph(COUNTS, BEGIN, END)
    np.testing.assert_allclose(q[:4], [1200, 1320, 1440, 1500])


def test_breakdown_flow_and_queue_discharge_by_hand():
    q = cap.flows_vph(COUNTS, BEGIN, END)   # 1200 1320 1440 1500 1440 | 1380 1200 1260 1320 1200
    d = cap.discharge(q, QUEUE, lanes=1, begin_s=BEGIN, sustain=3, persist=3)
    # the queue forms at interval 5 (t = 300 s), the first of 3 in a row with a queue
    assert d.breakdown_time == 300.0
    # the 3-interval means before it: 1320, 1420, 1460 -> the highest, 1460
    assert d.breakdown_flow == pytest.approx((1440 + 1500 + 1440) / 3)
    # the mean while the queue is there: (1380 + 1200 + 1260 + 1320 + 1200) / 5 = 1272
    assert d.discharge_rate == pytest.approx(1272.0)
    assert (d.discharge_intervals, d.queue_intervals) == (5, 5)
    # two open lanes share the same flows: half of each, per lane
    two = cap.discharge(q, QUEUE, lanes=2, begin_s=BEGIN, sustain=3, persist=3)
    assert (two.breakdown_flow, two.discharge_rate) == pytest.approx((730.0, 636.0))


def test_the_peak_flow_is_the_highest_sustained_queue_or_not():
    q = cap.flows_vph(COUNTS, BEGIN, END)   # 1200 1320 1440 1500 1440 | 1380 1200 1260 1320 1200
    # from the first full interval (1) on, the 3-interval means: 1420, 1460, 1440, 1340, ...: the highest, 1460
    assert cap.peak_flow(q, lanes=1, sustain=3) == pytest.approx((1440 + 1500 + 1440) / 3)
    assert cap.peak_flow(q, lanes=2, sustain=3) == pytest.approx(730.0)
    assert np.isnan(cap.peak_flow([0.0, 900.0], lanes=1, sustain=3))   # fewer full intervals than the window


def test_a_queue_that_clears_and_comes_back_counts_only_where_it_is():
    # the first vehicles reach the loop in interval 1 (600 veh/h): intervals 0 and 1 are the road filling up
    q = np.array([0, 600, 1000, 1800, 1600, 1400, 1500, 1700, 1300.0])
    queue = [False, False, False, False, True, True, False, True, True]
    d = cap.discharge(q, queue, 1, np.arange(9) * 60.0, sustain=2, persist=2)
    # breakdown at interval 4; from interval 2 on, one 2-window before it: (1000 + 1800)/2 = 1400
    assert d.breakdown_flow == pytest.approx(1400.0) and d.breakdown_time == 240.0
    # discharge over intervals 4, 5, 7, 8: (1600 + 1400 + 1700 + 1300)/4 = 1500
    assert d.discharge_rate == pytest.approx(1500.0) and d.discharge_intervals == 4
    assert cap.first_full_interval([0, 0, 300, 1200]) == 3 and cap.first_full_interval([0, 0]) == 0


def test_no_queue_no_discharge_and_a_queue_from_the_start_no_breakdown_flow():
    none = cap.discharge([1000.0] * 6, [False] * 6, 1, np.arange(6) * 60.0)
    assert math.isnan(none.discharge_rate) and math.isnan(none.breakdown_flow) and math.isnan(none.breakdown_time)
    early = cap.discharge([1000.0, 1200.0, 1100.0], [True] * 3, 1, [0.0, 60.0, 120.0], sustain=2, persist=2)
    assert early.discharge_rate == pytest.approx(1100.0) and math.isnan(early.breakdown_flow)


def test_the_queue_is_the_longest_lane_and_must_persist():
    # lane 0: 0, 50, 120 m; lane 1: 0, 110, 90 m -> longest 0, 110, 120; at 100 m: no, yes, yes
    assert list(cap.queue_present([[0, 50, 120], [0, 110, 90]], 100.0)) == [False, True, True]
    queue = [True, False, True, True, False, True, True, True]
    assert cap.breakdown_index(queue, 3) == 5
    assert cap.breakdown_index(queue, 2) == 2
    assert cap.breakdown_index(queue, 4) is None


def test_highest_sustained_needs_a_full_window():
    assert cap.highest_sustained([1, 5, 2, 8], 2) == pytest.approx(5.0)   # windows 3, 3.5, 5
    assert math.isnan(cap.highest_sustained([1, 2], 3))


def test_aggregate_sums_whole_groups():
    counts, begin, end = cap.aggregate(range(1, 12), np.arange(11) * 60.0, np.arange(1, 12) * 60.0, 5)
    # 1+2+3+4+5 = 15 and 6+...+10 = 40; the 11th interval is not a whole group
    assert list(counts) == [15, 40] and list(begin) == [0, 300] and list(end) == [300, 600]


def test_trips_count_the_wait_to_be_inserted():
    t = cap.trips([100, 200, 300], [10, 50, 90], [0, 10, 20], [True, True, False])
    # arrived vehicles only: travel (100 + 0 + 200 + 10)/2 = 155 s, delay (10 + 0 + 50 + 10)/2 = 35 s
    assert (t.travel_time, t.delay, t.vehicles) == (155.0, 35.0, 2)
    assert math.isnan(cap.trips([1.0], [1.0], [0.0], [False]).delay)


def test_a_conflict_logged_by_both_vehicles_counts_once():
    ego = ["a", "b", "a", "c", "d"]
    foe = ["b", "a", "c", "a", "e"]
    time = [10.0, 10.0, 20.0, 20.0, 30.0]
    ttc = [1.2, 1.2, 2.0, 2.0, math.nan]
    k = cap.conflicts(ego, foe, time, ttc, threshold_s=1.5)
    # two conflicts (a-b, a-c), the smallest TTC 1.2 s, one below 1.5 s; d-e has no TTC
    assert (k.min_ttc, k.below) == (1.2, 1)
    assert cap.conflicts(ego, foe, time, ttc, threshold_s=2.5).below == 2
    none = cap.conflicts([], [], [], [])
    assert math.isnan(none.min_ttc) and none.below == 0


def test_grams_per_vehicle_km():
    # 4000 mg over 2000 m = 4 g over 2 km = 2 g/km
    assert cap.per_vehicle_km([1000, 3000], [500, 1500]) == pytest.approx(2.0)
    assert math.isnan(cap.per_vehicle_km([1.0], [0.0]))
    assert cap.largest_queue([[0, 40.5], [300.0, 12]]) == 300.0 and cap.largest_queue([]) == 0.0


@pytest.mark.parametrize("df, t", [(1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (30, 2.0423)])
def test_student_t_quantiles_of_the_tables(df, t):
    assert cap.student_t_quantile(0.975, df) == pytest.approx(t, abs=1e-4)


def test_the_t_quantile_inverts_the_cdf():
    for df in (1, 3, 7, 50):
        for p in (0.6, 0.9, 0.995):
            assert cap.student_t_cdf(cap.student_t_quantile(p, df), df) == pytest.approx(p, abs=1e-10)


def test_mean_and_interval_over_seeds_by_hand():
    # 1..5: mean 3, s = sqrt(2.5), half-width t(0.975, 4) s / sqrt(5) = 2.77645 * 1.58114 / 2.23607 = 1.96324
    iv = cap.mean_interval([1, 2, 3, 4, 5, math.nan])
    assert iv.mean == 3.0 and iv.n == 5
    assert (iv.low, iv.high) == pytest.approx((3 - 1.96324, 3 + 1.96324), abs=1e-5)
    one = cap.mean_interval([7.0])
    assert one.mean == 7.0 and math.isnan(one.low) and one.n == 1
    assert math.isnan(cap.mean_interval([]).mean)

"""Platoons that form and split (control.formation), and v_d of many routes at once (ProfileStack): pure numpy."""
from __future__ import annotations

import numpy as np
import pytest

from sumo_platoon.analysis.formation import lifetimes, on_road, size_counts, size_groups, vehicles_by_size
from sumo_platoon.control.formation import CUT_IN, GAP, JOIN, LANE_CHANGE, REFUSED, ROUTES, SIZE_CAP, SPLIT, chains, \
    update_links
from sumo_platoon.control.profile import ProfileStack, SpeedProfile

NONE = np.nan


def links(link, lead, gap, parts=None, has=None, **kw):
    n = len(link)
    lead = np.array(lead)
    gap = np.array(gap, dtype=float)
    has = ~np.isnan(gap) if has is None else np.array(has)
    parts = np.zeros(n, dtype=bool) if parts is None else np.array(parts)
    opts = {"join_distance": 100.0, "split_distance": 150.0, "max_size": 10} | kw
    return update_links(np.array(link), lead, has, gap, parts, **opts)


def test_chains_give_each_row_its_head_and_place():
    # rows 0 <- 2 <- 1 (1 follows 2 follows 0), and 3 alone
    head, place = chains(np.array([-1, 2, 0, -1]))
    assert head.tolist() == [0, 0, 0, 3]
    assert place.tolist() == [1, 3, 2, 1]


def _random_links(rng, n):
    """Links of n rows in random chains."""
    order = rng.permutation(n)
    link = np.full(n, -1)
    for a, b in zip(order[:-1], order[1:]):
        if rng.random() < 0.7:
            link[b] = a
    return link


def test_the_last_chains_remembered_are_the_chains_of_the_links_asked():
    from sumo_platoon.sumo.step.forming import LastChains

    rng = np.random.default_rng(5)
    last, asked = LastChains(), []
    for _ in range(300):
        if asked and rng.random() < 0.5:   # the same links again, as a new array
            link = asked[-1].copy()
        else:
            link = _random_links(rng, int(rng.integers(0, 12)))
        asked.append(link)
        head, place = last(link)
        want = chains(link)
        assert head.tolist() == want[0].tolist() and place.tolist() == want[1].tolist()
        assert not head.flags.writeable   # its own arrays: a caller cannot change what it remembers
    for _ in range(50):   # the same answers through update_links as with chains itself
        n = int(rng.integers(1, 12))
        link, lead = _random_links(rng, n), rng.integers(-1, n, n)
        gap = rng.uniform(0.0, 200.0, n)
        kw = {"join_distance": 100.0, "split_distance": 150.0, "max_size": int(rng.integers(1, 5))}
        args = (link, lead, ~np.isnan(gap), gap, np.zeros(n, dtype=bool))
        mine, ev = update_links(*args, **kw, chains_of=last)
        pure, ev0 = update_links(*args, **kw)
        assert mine.tolist() == pure.tolist() and ev == ev0


def test_a_head_joins_the_automated_vehicle_ahead_within_the_join_distance():
    new, ev = links([-1, -1, -1], lead=[-1, 0, 1], gap=[NONE, 40.0, 120.0])
    assert new.tolist() == [-1, 0, -1]          # 2 is 120 m behind 1: beyond the 100 m join distance
    assert list(zip(ev.rows, ev.events)) == [(1, JOIN)]


def test_links_split_for_a_cut_in_a_lane_change_a_gap_and_parting_routes():
    # four followers linked to row 0..3's vehicle ahead; each loses it another way
    link = [-1, 0, -1, 2, -1, 4, -1, 6]
    lead = [-1, -1, -1, 0, -1, 4, -1, 6]   # 1: a human now ahead; 3: another automated vehicle; 5, 7: still theirs
    gap = [NONE, 8.0, NONE, 30.0, NONE, 160.0, NONE, 30.0]
    parts = [False] * 7 + [True]
    new, ev = links(link, lead, gap, parts)
    assert new.tolist() == [-1, -1, -1, 0, -1, -1, -1, -1]   # 3 follows 0 now: it joins 0's platoon at once
    splits = {r: reason for r, e, reason in zip(ev.rows, ev.events, ev.reasons) if e == SPLIT}
    assert splits == {1: CUT_IN, 3: LANE_CHANGE, 5: GAP, 7: ROUTES}
    assert [(r, e) for r, e in zip(ev.rows, ev.events) if e == JOIN] == [(3, JOIN)]


def test_the_size_cap_refuses_a_join_that_would_make_the_platoon_too_long():
    # a platoon of three (0 <- 1 <- 2) and one of two (3 <- 4) behind it; 3 is 50 m behind 2
    link = [-1, 0, 1, -1, 3]
    new, ev = links(link, lead=[-1, 0, 1, 2, 3], gap=[NONE, 20.0, 20.0, 50.0, 20.0], max_size=4)
    assert new.tolist() == link                   # 3 + 2 > 4: refused
    assert list(zip(ev.rows, ev.events, ev.reasons)) == [(3, REFUSED, SIZE_CAP)]
    new, ev = links(link, lead=[-1, 0, 1, 2, 3], gap=[NONE, 20.0, 20.0, 50.0, 20.0], max_size=5)
    assert new.tolist() == [-1, 0, 1, 2, 3]      # 3 + 2 = 5: one platoon
    head, place = chains(new)
    assert head.tolist() == [0] * 5 and place.tolist() == [1, 2, 3, 4, 5]


def test_one_follower_per_vehicle():
    # two heads both see row 0 ahead (two lanes merging into one): the first joins, the other stays a head
    new, ev = links([-1, -1, -1], lead=[-1, 0, 0], gap=[NONE, 30.0, 35.0])
    assert new.tolist() == [-1, 0, -1] and ev.rows == [1]


def test_lifetimes_and_sizes_of_a_size_log():
    time = [0.0, 1.0, 2.0, 1.0, 2.0, 3.0, 4.0]
    platoon = [7, 7, 7, 9, 9, 9, 9]
    size = [2, 3, 3, 2, 2, 5, 4]
    life = lifetimes(time, platoon, size)
    assert life["platoon"].tolist() == [7, 9]
    assert life["lifetime"].tolist() == [2.0, 3.0] and life["largest"].tolist() == [3, 5]
    assert size_counts(size) == {"2": 3, "3": 2, "4": 1, "5": 1}


def test_a_profile_stack_gives_each_row_its_own_profile_bit_for_bit():
    a = SpeedProfile.from_limits([0, 1000, 2000], [990, 1990, 3000], [25, 15, 25], 500)
    b = SpeedProfile.from_limits([0, 400], [390, 900], [33.3, 22.2], 300)
    stack = ProfileStack(1e5)
    ka, kb = stack.add(a), stack.add(b)
    x = np.array([-5.0, 0.0, 500.0, 995.0, 1200.0, 2500.0, 3100.0, -20.0, 100.0, 395.0, 1000.0])
    keys = np.array([ka] * 7 + [kb] * 4)
    v, dv = stack.evaluate(x, keys)
    np.testing.assert_allclose(v[:7], a(x[:7]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(v[7:], b(x[7:]), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(dv[:7], a.derivative(x[:7]))
    np.testing.assert_array_equal(dv[7:], b.derivative(x[7:]))
    stack.replace(kb, SpeedProfile.constant(10.0))
    assert stack.evaluate(np.array([200.0]), np.array([kb]))[0].tolist() == [10.0]
    with pytest.raises(ValueError, match="does not fit"):
        ProfileStack(1000.0).add(a)


def test_vehicles_by_size_counts_each_second_and_fills_the_seconds_without_a_platoon():
    # t = 0: platoons of 2 and 3; t = 1: one of 3; t = 2: none (no row); t = 3: two of 2
    time = [0.0, 0.0, 1.0, 3.0, 3.0]
    size = [2, 3, 3, 2, 2]
    grid, sizes, vehicles = vehicles_by_size(time, size)
    assert grid.tolist() == [0.0, 1.0, 2.0, 3.0] and sizes.tolist() == [2, 3]
    assert vehicles.tolist() == [[2, 3], [0, 3], [0, 0], [4, 0]]   # size x platoons of that size


def test_two_records_on_one_second_of_the_grid_give_their_mean():
    # the recording's phase moved (a step with no automated vehicle): 1.0 and 1.4 both round to 1
    grid, _, vehicles = vehicles_by_size([0.0, 1.0, 1.4], [4, 4, 2])
    assert grid.tolist() == [0.0, 1.0] and vehicles.tolist() == [[0, 4], [1, 2]]


def test_on_road_counts_enters_less_leaves():
    t = [0.5, 0.5, 1.0, 2.0, 2.5, 3.0]
    event = ["enter", "enter", "join", "leave", "enter", "split"]
    assert on_road(t, event, [0.0, 0.5, 1.0, 2.0, 3.0]).tolist() == [0, 2, 2, 1, 2]


def test_size_groups_keep_each_size_until_there_are_too_many():
    assert size_groups([2, 5, 3]) == [(2, 2), (3, 3), (5, 5)]
    groups = size_groups(range(2, 41), most=5)
    assert groups[0][0] == 2 and groups[-1][1] == 40 and len(groups) <= 5
    assert all(b[0] == a[1] + 1 for a, b in zip(groups, groups[1:]))   # no size left out

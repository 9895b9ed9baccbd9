"""Rows of vehicles that come and go, and the per-vehicle state of the models that follows them (no SUMO)."""
from __future__ import annotations

import numpy as np

from sumo_platoon.control.estimate import Estimator
from sumo_platoon.control.options import Actuator, ControlOptions, Sensor, V2VOptions
from sumo_platoon.sumo.step.rows import Places, Region, Rows


def options(**kw) -> ControlOptions:
    opt = ControlOptions.paper(1)
    for k, v in kw.items():
        setattr(opt, k, v)
    return opt


def test_a_row_that_goes_is_replaced_by_the_last_and_its_place_is_given_again():
    grown = []
    rows = Rows({"ids": (object, None), "link": (np.int64, -1)}, refs=("link",), capacity=2)
    places = Places(on_grow=grown.append)
    given = {}
    for v in "abc":                                   # a third row: the arrays double
        rows.add(v)
        given[v] = places.take()
    assert list(given.values()) == [0, 1, 2] and grown == [1, 2, 3] and rows.arrays["link"].size == 4
    rows.arrays["link"][1] = 2                        # b follows c
    rows.remove(0)                                    # a goes: c (the last row) takes row 0
    places.give(given["a"])
    assert rows.ids == ["c", "b"] and rows.slot == {"c": 0, "b": 1}
    assert rows["link"].tolist() == [-1, 0]           # b still follows c, now in row 0
    assert (rows.add("d"), places.take()) == (2, 0) and grown == [1, 2, 3]   # a's place again, no new room


def test_the_fixed_blocks_keep_their_order_and_the_rows_behind_them_their_links():
    rows = Rows({"ids": (object, None), "link": (np.int64, -1)}, refs=("link",), capacity=2)
    traffic = Region(rows)
    for v in "xyz":
        traffic.add(v)
    traffic.col("link")[2] = 1                        # z follows y
    assert rows.insert(0, ["p1", "p2"]) == slice(0, 2) and rows.fixed == 2
    assert rows.ids == ["p1", "p2", "x", "y", "z"] and traffic.ids == ["x", "y", "z"]
    assert traffic["link"].tolist() == [-1, -1, 1]    # links count from the region's first row: unchanged
    rows.insert(2, ["p3"])                            # a member joins the block's tail
    rows.remove(0)                                    # its leader leaves: the order is kept
    assert rows.ids == ["p2", "p3", "x", "y", "z"] and rows.fixed == 2
    assert rows.slot == {"x": 2, "y": 3, "z": 4} and [rows.fixed_row(v) for v in ("p2", "p3", "x")] == [0, 1, None]
    traffic.remove(0)                                 # x goes: z takes its row, y's follower follows it there
    assert traffic.ids == ["z", "y"] and traffic["link"].tolist() == [1, -1] and traffic.row("y") == 1


def test_a_cleared_sensor_place_sees_its_first_measurement_until_the_delay_has_built_up():
    dt, steps = 0.1, 6
    s = Sensor(2, options(delay=0.2), dt)        # D = 2 steps
    fresh = Sensor(1, options(delay=0.2), dt)
    seen, alone = [], []
    for k in range(steps):
        x = np.array([10.0 * k, 100.0 + k])
        if k == 3:
            s.clear([1])                          # place 1: a new vehicle (or a new one ahead) from step 3 on
        got = s.measure(np.arange(2), x, np.ones(2), x + 5.0, np.ones(2))
        seen.append(got[0].tolist())
        if k >= 3:
            alone.append(fresh.measure(np.arange(1), x[1:], np.ones(1), x[1:] + 5.0, np.ones(1))[0][0])
    assert [row[0] for row in seen] == [0.0, 0.0, 0.0, 10.0, 20.0, 30.0]   # two steps late, the first held
    assert [row[1] for row in seen[3:]] == alone == [103.0, 103.0, 103.0]  # as a sensor of its own would
    s.grow(3)
    assert s.ring.shape == (3, 4, 3) and s.seen.tolist()[:2] == [6, 3]


def test_the_actuator_and_the_estimator_grow_and_start_places_afresh():
    act = Actuator(1, options(lag=0.5), 0.1)
    act.commit(np.array([0]), np.array([1.5]))
    act.grow(3)
    assert act.accel.tolist() == [1.5, 0.0, 0.0]
    act.clear([0])
    assert act.accel.tolist() == [0.0, 0.0, 0.0]
    v2v = V2VOptions(rate=10.0, latency=0.1, loss_rate=0.2, burst_length=2.0, seed=1)
    est = Estimator(1, options(delay=0.2, compensation=True, v2v=v2v), 0.1)
    est.grow(4)
    assert est.sensor.ring.shape[2] == 4 and est.predictor.n == 4 and est.channel.links == 4
    assert est.channel.loss.bad.size == 4
    idx = np.arange(4)
    x = np.array([40.0, 30.0, 20.0, 10.0])
    est.estimate(idx, x, np.ones(4), np.r_[np.nan, x[:-1]], np.r_[np.nan, np.ones(3)])
    est.commit(idx, np.zeros(4), np.zeros(4))
    est.restart([2])
    assert est.predictor.seen.tolist() == [1, 1, 0, 1] and est.sensor.seen.tolist() == [1, 1, 0, 1]
    assert not est.predictor.kalman.ready[2]

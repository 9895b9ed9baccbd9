"""The fleet's layout: kept from the last one while the same platoons drive, it is the layout formed afresh (no SUMO)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from sumo_platoon.control.options import ControlOptions
from sumo_platoon.control.profile import BlendedProfile, SpeedProfile
from sumo_platoon.sumo.step.drivers import ChainPass, Policy
from sumo_platoon.sumo.step.fleet import Fleet
from sumo_platoon.sumo.step.layout import STAGE_LISTS, Layout
from sumo_platoon.sumo.step.road import Road
from sumo_platoon.sumo.step.setup import make_platoon


class Takeover:
    """The kernel calls of a vehicle that joins (nothing else is asked of it here)."""

    def take_control(self, ids) -> None:
        pass

    def keep_lane(self, ids) -> None:
        pass

    def min_gaps(self, ids):
        return np.full(len(ids), 2.5)


def fleet_of_every_kind() -> Fleet:
    """Platoons of every kind a stage list picks: chains with two headways, a radar, a safety cap, an actuator,
    lane moves, SUMO's model, a blending v_d; two profiles equal by their knots, one other."""
    flat = SpeedProfile(np.array([0.0, 1e4]), np.array([20.0, 20.0]))
    same = SpeedProfile(np.array([0.0, 1e4]), np.array([20.0, 20.0]))
    slow = SpeedProfile(np.array([0.0, 1e4]), np.array([15.0, 15.0]))
    paper = ControlOptions.paper(8)
    kinds = [("a", Policy(1.0, paper), flat, ()), ("b", Policy(1.3, paper), same, ()),
             ("c", Policy(1.0, paper, "radar", 150.0, 9.0), flat, ()),
             ("d", Policy(1.0, paper, safety_decel=4.0), slow, ("move",)),
             ("e", Policy(1.0, replace(paper, lag=0.5)), flat, ()),
             ("f", Policy(1.0, None), slow, ()),
             ("g", Policy(1.0, paper), BlendedProfile(flat, slow, 0.0, 10.0), ()),
             ("h", Policy(1.2, paper), flat, ())]
    platoons = []
    for name, policy, profile, moves in kinds:
        ids = [f"{name}.{k}" for k in range(5)]
        road = Road(None, profile, policy.time_headway, lane_moves=moves, route_length=1e4)
        platoons.append(make_platoon(ids, np.arange(5.0) * -25.0, 5.0, road, policy, 0.1, id=name))
    return Fleet(Takeover(), platoons, 0.1)


def assert_same_layout(kept: Layout, fresh: Layout) -> None:
    """Every field of the two layouts is equal (the passes' and the lists' platoons the same objects)."""
    assert kept.live == fresh.live and kept.commanded == fresh.commanded and kept.fixed == fresh.fixed
    for name in ("bounds", "ids", "index", "number", "length_ahead"):
        a, b = getattr(kept, name), getattr(fresh, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert kept.rows == fresh.rows and kept.caps == fresh.caps
    span_a, span_b = kept.number_span, fresh.number_span
    assert type(span_a) is type(span_b) and np.array_equal(np.arange(100)[span_a], np.arange(100)[span_b])
    for name in [*STAGE_LISTS, "feedforward"]:
        assert getattr(kept, name) == getattr(fresh, name), name
    assert len(kept.passes) == len(fresh.passes)
    for (drive_a, rows_a, platoons_a), (drive_b, rows_b, platoons_b) in zip(kept.passes, fresh.passes):
        assert rows_a == rows_b and platoons_a == platoons_b and type(drive_a) is type(drive_b)
        if isinstance(drive_a, ChainPass):
            for name in ("leaders", "time_headway", "length_ahead"):
                a, b = np.asarray(getattr(drive_a, name)), np.asarray(getattr(drive_b, name))
                assert a.dtype == b.dtype and np.array_equal(a, b), name
        else:
            assert drive_a is drive_b
    assert len(kept.profiles) == len(fresh.profiles)
    for (prof_a, rows_a), (prof_b, rows_b) in zip(kept.profiles, fresh.profiles):
        assert prof_a is prof_b and np.array_equal(np.arange(200)[rows_a], np.arange(200)[rows_b])
    assert kept.limit_polls == fresh.limit_polls


def test_a_layout_kept_through_random_joins_and_leaves_is_the_layout_formed_afresh():
    rng = np.random.default_rng(7)
    fleet = fleet_of_every_kind()
    joined, kept, same_blocks, formed = 0, 0, 0, 0

    def join(p) -> None:
        nonlocal joined
        if p.driver.policy.options is None or not p.driver.keeps_state:   # the actuator's platoon refuses joins
            joined += 1
            p.join(f"{p.id}.new{joined}", -200.0 - joined, 4.0 + rng.random())

    for step in range(400):
        p = fleet.platoons[rng.integers(len(fleet.platoons))]
        starts = [q.start for q in fleet.platoons]
        if rng.random() < (0.7 if step < 150 else 0.3) and p.stop > p.start:   # platoons empty, then drive again
            fleet.drop([str(fleet.rows.ids[p.start + rng.integers(p.stop - p.start)])])
            if step >= 150 and rng.random() < 0.4:   # and one joins in its place: the same blocks
                join(p)
        else:
            join(p)
        fleet.form()
        kept += fleet.layout.kept
        same_blocks += fleet.layout.kept and [q.start for q in fleet.platoons] == starts
        formed += not fleet.layout.kept   # a platoon emptied or drove again: the who formed afresh
        assert_same_layout(fleet.layout, Layout(fleet.rows, fleet.platoons, fleet.merge))
    assert kept > 100 and same_blocks > 30 and formed > 5   # every way was taken

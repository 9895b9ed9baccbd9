"""What the automated vehicles keep of the vehicles seen ahead stays bounded, and forgetting changes nothing.

Unit tests of the safe-speed guard (:class:`~sumo_platoon.sumo.step.sumo_safe_speed.SumoSafeSpeed`, with a
kernel that answers fixed numbers: the guard's own arithmetic is what is tested) and of the numbering the
estimate gives the human vehicles ahead (:class:`~sumo_platoon.sumo.step.traffic_drive.Numbering`).  The runs
in test_automation.py drive both through real SUMO.
"""
from __future__ import annotations

import numpy as np

from sumo_platoon.sumo.step import sumo_safe_speed
from sumo_platoon.sumo.step.sumo_safe_speed import SumoSafeSpeed
from sumo_platoon.sumo.step.traffic_drive import Numbering


class Answers:
    """What SUMO would say: each leader's braking from its name, a safe speed from the gap; what was asked."""

    def __init__(self):
        self.decels_read = 0
        self.modes: list[tuple[str, int]] = []

    def acceleration_limits(self, vid):
        return 2.6, 50.0

    def apparent_decels(self, ids):
        self.decels_read += len(ids)
        return np.array([4.5 + int(v.split(".")[1]) % 3 for v in ids])

    def follow_speeds(self, ids, speeds, gaps, leader_speeds, leader_decels, leaders):
        return np.minimum(speeds + 1.0, gaps / 1.5 + 0.1 * np.asarray(leader_decels))

    def set_speed_mode(self, vid, mode):
        self.modes.append((vid, mode))


def drive(guard: SumoSafeSpeed, steps: int, n: int = 20) -> None:
    """``n`` automated vehicles, each behind a human car drawn every step from 3,000 (most seen once or twice)."""
    ids = [f"auto.{k}" for k in range(n)]
    accel, max_speed = (np.array(x) for x in zip(*map(guard.limits, ids)))
    off = np.zeros(n, dtype=bool)
    rng = np.random.default_rng(3)
    for _ in range(steps):
        leaders = [f"car.{k}" for k in rng.choice(3000, n, replace=False)]
        speed = rng.uniform(10.0, 30.0, n)
        gap = rng.uniform(5.0, 60.0, n)
        gap[::7] = np.nan   # nothing ahead
        guard.apply(ids, speed, speed + rng.uniform(-1.0, 2.0, n), gap, leaders, rng.uniform(10.0, 30.0, n),
                    accel, max_speed, off)


def test_the_braking_of_vehicles_no_longer_ahead_is_forgotten_and_nothing_else_changes(monkeypatch):
    kept = Answers()
    with monkeypatch.context() as m:
        m.setattr(sumo_safe_speed, "FORGET_BEYOND", 10 ** 9)   # nothing forgotten
        kept_guard = SumoSafeSpeed(kept, 31, 0.1)
        drive(kept_guard, steps=100)
    forgetting = Answers()
    guard = SumoSafeSpeed(forgetting, 31, 0.1)
    drive(guard, steps=100)
    # 100 steps of 17 leaders each: kept without bound, about 1,300 names
    assert len(guard.decel_of) <= 2 * 20 + sumo_safe_speed.FORGET_BEYOND
    assert forgetting.modes == kept.modes and guard.off_steps > 0
    assert forgetting.decels_read > kept.decels_read == len(kept_guard.decel_of) > 1000   # read again once forgotten


def test_a_name_keeps_its_number_a_forgotten_one_gets_a_new_one_and_no_number_is_given_twice():
    names = Numbering(100)
    assert names.numbers(["a", "b", "a"]) == [100, 101, 100]
    names.forget({101})   # "a"'s number is held by no row any more
    assert len(names) == 1
    assert names.numbers(["b", "a", "c"]) == [101, 102, 103]   # b kept; a seen again is a new vehicle ahead
    rng = np.random.default_rng(1)
    given = set()
    for _ in range(50):   # what the estimate does each step: number the cars ahead, forget those no row holds
        ahead = names.numbers([f"car.{k}" for k in rng.choice(400, 30, replace=False)])
        given |= set(ahead)
        names.forget(set(ahead))
        assert len(names) <= 30
    assert names.next - 100 == len(given) + 4   # every number was new when given (100-103 before the loop)

"""The comparison metrics on hand-made trajectories with known answers (no SUMO)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.analysis import comparison as cm


def platoon_frame(time, x, v, T=1.0, length=5.0, v_desired=None):
    """A trajectories frame from position and speed arrays of shape (steps, vehicles), leader first."""
    time = np.asarray(time, float)
    x = np.asarray(x, float)
    v = np.asarray(v, float)
    steps, n = x.shape
    vd = np.broadcast_to(v if v_desired is None else np.asarray(v_desired, float), x.shape)
    rows = []
    for k in range(steps):
        for i in range(n):
            spacing = x[k, i - 1] - x[k, i] if i else math.nan
            rows.append({"time": time[k], "index": i + 1, "x": x[k, i], "speed": v[k, i],
                         "v_desired": vd[k, i], "e1": v[k, i] - vd[k, i],
                         "e2": spacing - T * v[k, i] if i else math.nan,
                         "headway": spacing / v[k, i] if i else math.nan,
                         "gap": spacing - length if i else math.nan})
    return pd.DataFrame(rows)


def test_known_headway_band():
    t = np.arange(0, 10, 0.1)
    v = np.full((t.size, 3), 10.0)
    # vehicle 2 exactly 12 m behind (1.2 s), vehicle 3 a spacing growing from 15 to 24.9 m
    x = np.stack([100 + 10 * t, 88 + 10 * t, 85 + 10 * t - t], axis=1)
    v[:, 2] = 9.0
    lo, hi = cm.follower_headway_band(platoon_frame(t, x, v))
    assert lo == pytest.approx(min(1.2, 3 / 9.0))
    assert hi == pytest.approx((3 + 9.9) / 9.0)


def test_known_time_to_collision_and_contact():
    t = np.array([0.0, 1.0])
    # follower 2 m/s faster, gap 20 m then 18 m: TTC 10 s then 9 s
    x = np.array([[100.0, 75.0], [110.0, 87.0]])
    v = np.array([[10.0, 12.0], [10.0, 12.0]])
    assert cm.min_time_to_collision(platoon_frame(t, x, v)) == pytest.approx(9.0)
    # nobody closing in: infinite
    assert math.isinf(cm.min_time_to_collision(platoon_frame(t, x, np.full((2, 2), 10.0))))
    # the follower's front reaches the leader's rear: a collision is TTC 0
    x_hit = np.array([[100.0, 75.0], [110.0, 105.5]])
    assert cm.min_time_to_collision(platoon_frame(t, x_hit, v)) == 0.0


def test_known_jerk_and_deceleration():
    dt = 0.1
    t = np.arange(0, 5, dt)
    jerk = -0.8  # m/s^3, constant from t = 0
    v = 20 + 0.5 * jerk * t ** 2
    x = np.cumsum(v) * dt
    decel, jmax = cm.max_deceleration_and_jerk(platoon_frame(t, x[:, None], v[:, None]))
    assert jmax == pytest.approx(0.8, rel=1e-6)
    # deceleration of the last step (speed difference) is |jerk| * (t_end - dt/2)
    assert decel == pytest.approx(0.8 * (t[-1] - dt / 2), rel=1e-6)


def test_speed_error_rms_and_max():
    t = np.arange(4.0)
    v = np.array([[10.0], [11.0], [9.0], [10.0]])
    rms, emax = cm.speed_error_rms_max(platoon_frame(t, np.zeros((4, 1)) + t[:, None], v, v_desired=10.0))
    assert rms == pytest.approx(math.sqrt(0.5))
    assert emax == pytest.approx(1.0)


def test_zone_crossings_travel_time_and_entry_speed():
    # one vehicle at 20 m/s until x = 1100 (t = 55 s), then 10 m/s; the zone runs from 1000 to 1500 m
    t = np.arange(0, 120, 0.5)
    x = np.where(t < 55, 20 * t, 1100 + 10 * (t - 55))
    v = np.where(t < 55, 20.0, 10.0)
    traj = platoon_frame(t, x[:, None], v[:, None])
    zone = cm.zone_from_profile([0, 500, 1000, 1500, 2000], [20, 20, 10, 10, 20])
    assert zone == (1000.0, 1500.0, 10.0)
    # enters at t = 50 s, leaves at 55 + 400/10 = 95 s
    assert cm.zone_travel_times(traj, *zone[:2]).tolist() == pytest.approx([45.0])
    assert cm.worst_entry_overspeed(traj, zone[0], zone[2]) == pytest.approx(10.0)
    # a vehicle that never reaches the zone's end is left out
    assert cm.zone_travel_times(traj[traj["time"] < 90], *zone[:2]).empty


def test_string_stability_ratio_of_a_decaying_disturbance():
    t = np.arange(0, 10, 0.1)
    n = 5
    x = np.zeros((t.size, n))
    v = np.full((t.size, n), 10.0)
    for i in range(n):
        x[:, i] = 200 - 10 * i + 10 * t
    x[:, 2] += 4.0 * np.exp(-t)        # vehicle 3: e2 up to 4 m
    x[:, 4] += 1.0 * np.exp(-t)        # vehicle 5 (last): up to 1 m, but vehicle 4's e2 is then -1 m
    traj = platoon_frame(t, x, v)
    assert cm.string_stability_ratio(traj) == pytest.approx(1.0 / 4.0)


def test_per_vehicle_km_and_detector_flow():
    assert cm.per_vehicle_km(150_000.0, 1000.0) == pytest.approx(150.0)  # 150 g over 1 km
    # validation.csv: one flow per detector; only the loops (E1) inside the zone count
    val = pd.DataFrame({"kind": ["E1", "E1", "E2", "E1"], "x": [500.0, 1200.0, 1200.0, 1400.0],
                        "flow": [1000.0, 3600.0, 9999.0, 3400.0]})
    assert cm.zone_flow_from_detectors(val, 1000.0, 1500.0) == pytest.approx(3500.0)
    # detectors.csv: intervals nobody passed are left out
    det = pd.DataFrame({"kind": ["E1", "E1"], "x": [1200.0, 1200.0], "flow": [3240.0, 0.0], "vehicles": [9, 0]})
    assert cm.zone_flow_from_detectors(det, 1000.0, 1500.0) == pytest.approx(3240.0)
    assert math.isnan(cm.zone_flow_from_detectors(pd.DataFrame({"a": [1]}), 0, 1))

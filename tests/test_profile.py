"""The speed profile v_d(x): ramps from lane limits, Lipschitz, refusal of M >= 1/T."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from sumo_platoon.sumo.prepare.network import build_network
from sumo_platoon.sumo.route.network import Network, route_geometry
from sumo_platoon.control.profile import ProfileError, SpeedProfile
from sumo_platoon.sumo.prepare.inputs import speed_profile

ROOT = __import__("pathlib").Path(__file__).parents[1]


def test_drop_ramp_ends_where_zone_begins_and_rise_starts_where_it_ends():
    p = SpeedProfile.from_limits([0.0, 3000.0, 5500.0], [3000.0, 5500.0, 7500.0], [20.0, 10.0, 20.0], 500.0)
    assert_allclose(p([0.0, 2500.0, 2750.0, 3000.0, 4000.0, 5500.0, 5750.0, 6000.0, 7000.0]),
                    [20, 20, 15, 10, 10, 10, 15, 20, 20])
    assert_allclose(p.derivative([2400.0, 2600.0, 3100.0, 5600.0, 6100.0]), [0, -0.02, 0, 0.02, 0])
    assert p.lipschitz == pytest.approx(0.02)
    assert p.v_min == 10.0 and p.v_max == 20.0


def test_constant_limit_needs_no_ramp():
    p = SpeedProfile.from_limits([0.0, 100.0], [100.0, 200.0], [13.9, 13.9], 0.0)
    assert_allclose(p([0.0, 150.0, 1e6]), 13.9)
    assert p.lipschitz == 0.0


def test_close_changes_never_exceed_any_limit():
    starts = np.array([0.0, 1000.0, 1100.0, 1200.0, 2000.0])
    ends = np.array([1000.0, 1100.0, 1200.0, 2000.0, 4000.0])
    limits = np.array([30.0, 10.0, 25.0, 5.0, 30.0])
    p = SpeedProfile.from_limits(starts, ends, limits, 400.0)
    x = np.linspace(0, 4000, 40001)
    k = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, 4)
    assert np.all(p(x) <= limits[k] + 1e-9)
    slopes = np.abs(np.diff(p(x)) / np.diff(x))
    assert slopes.max() <= p.lipschitz + 1e-9
    # the steepest ramp is the 30 -> 5 descent spread over 400 m... or closer ones
    assert p.lipschitz == pytest.approx(max(20, 15, 20, 25) / 400.0)


@pytest.mark.parametrize("ramp, ok", [(500.0, True), (11.0, True), (10.0, False), (5.0, False)])
def test_theorem_condition_M_below_one_over_T(ramp, ok):
    p = SpeedProfile.from_limits([0.0, 1000.0], [1000.0, 2000.0], [20.0, 10.0], ramp)
    if ok:
        p.check_theorem(1.0)
    else:
        with pytest.raises(ProfileError, match="ramp_length"):
            p.check_theorem(1.0)


def test_step_change_without_ramp_is_refused():
    with pytest.raises(ProfileError, match="ramp_length must be > 0"):
        SpeedProfile.from_limits([0.0, 1000.0], [1000.0, 2000.0], [20.0, 10.0], 0.0)


def test_profile_from_sumo_lanes_ignores_junction_lanes(tmp_path):
    net_path = build_network(ROOT / "scenarios/networks/workzone.nod.xml",
                             ROOT / "scenarios/networks/workzone.edg.xml", tmp_path / "wz.net.xml")
    net = Network.read(net_path)
    geom = route_geometry(net, ["upstream", "zone", "downstream"], 0)
    # junction lanes lie between the edges on the route coordinate ...
    gaps = geom.start[1:] - geom.end[:-1]
    assert np.all(gaps > 0)
    internal_speeds = {ln.speed for ln in net.internal.values()}
    assert 15.0 in internal_speeds  # netconvert's own speed on the junction lanes
    p = speed_profile(geom, 500.0)
    # ... but carry no limit of their own: v_d is a ramp 20 -> 10 ending at the zone's start
    assert_allclose(p(geom.start[1]), 10.0)
    assert_allclose(p(geom.start[1] - 500.0), 20.0)
    assert_allclose(p(geom.end[1]), 10.0)
    assert_allclose(p(geom.end[1] + 500.0), 20.0)
    mid_gap = 0.5 * (geom.end[0] + geom.start[1])
    assert p(mid_gap) < 10.01
    assert_allclose(geom.speed_limit, [20.0, 10.0, 20.0])

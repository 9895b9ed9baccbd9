"""The switched feedback (paper eq. 1) against hand-computed values and its defining property."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from sumo_platoon.control.law import SPACING, SPEED, switched_feedback
from sumo_platoon.control.profile import SpeedProfile


def test_leader_uses_speed_branch_alone():
    # leader at 18 m/s on a ramp where v_d = 20 m/s and v_d' = -0.02 1/s:
    # e1 = -2, u = 18*(-0.02) - (-2) = 1.64
    fb = switched_feedback([100.0], [18.0], [20.0], [-0.02], 1.0)
    assert fb.mode[0] == SPEED
    assert_allclose(fb.accel, [1.64])
    assert_allclose(fb.speed_error, [-2.0])
    assert np.isnan(fb.spacing_error[0])


def test_spacing_branch_by_hand():
    # follower 30 m behind a leader at 21 m/s, own speed 20, v_d = 19.5, T = 1:
    # e1 = 0.5, e2 = 30 - 20 = 10 > |e1|  ->  u = (10 + 21 - 20)/1 = 11
    fb = switched_feedback([130.0, 100.0], [21.0, 20.0], [21.0, 19.5], [0.0, 0.0], 1.0)
    assert fb.mode[1] == SPACING
    assert_allclose(fb.spacing_error[1], 10.0)
    assert_allclose(fb.accel[1], 11.0)
    # with T = 2: e2 = 30 - 40 = -10, u = (-10 + 1)/2 = -4.5
    fb = switched_feedback([130.0, 100.0], [21.0, 20.0], [21.0, 19.5], [0.0, 0.0], 2.0)
    assert fb.mode[1] == SPACING
    assert_allclose(fb.accel[1], -4.5)


def test_speed_branch_follower_by_hand():
    # e1 = 15 - 12 = 3, e2 = 16 - 15 = 1: speed branch, u = 15*0.01 - 3 = -2.85
    fb = switched_feedback([50.0, 34.0], [12.0, 15.0], [12.0, 12.0], [0.0, 0.01], 1.0)
    assert fb.mode[1] == SPEED
    assert_allclose(fb.accel[1], -2.85)


def test_tie_goes_to_speed_branch():
    # |e1| = |e2| = 1 exactly: eq. (1) takes the speed branch
    fb = switched_feedback([31.0, 10.0], [20.0, 20.0], [20.0, 19.0], [0.0, 0.0], 1.0)
    assert_allclose(np.abs(fb.speed_error[1]), np.abs(fb.spacing_error[1]))
    assert fb.mode[1] == SPEED
    assert_allclose(fb.accel[1], -1.0)


PROFILE = SpeedProfile.from_limits([0.0, 1000.0], [1000.0, 3000.0], [20.0, 10.0], 500.0)


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(2, 6),
    data=st.data(),
)
def test_active_error_decays_at_rate_one(n, data):
    """Advance the exact double-integrator dynamics a tiny step under the law:
    the active error's time derivative is minus itself (the inactive one moves freely)."""
    gaps = np.array(data.draw(st.lists(st.floats(5.0, 60.0), min_size=n - 1, max_size=n - 1)))
    x = data.draw(st.floats(300.0, 2900.0)) - np.r_[0.0, np.cumsum(gaps)]  # across the ramp
    y = np.array(data.draw(st.lists(st.floats(0.5, 30.0), min_size=n, max_size=n)))
    T = data.draw(st.floats(0.5, 2.0))
    # keep clear of the profile's knots, where v_d' jumps
    if np.any(np.min(np.abs(x[:, None] - PROFILE.knots_x[None, :]), axis=1) < 1.0):
        return
    fb = switched_feedback(x, y, PROFILE(x), PROFILE.derivative(x), T)
    h = 1e-6
    x2, y2 = x + y * h + 0.5 * fb.accel * h * h, y + fb.accel * h
    e1_dot = ((y2 - PROFILE(x2)) - (y - PROFILE(x))) / h
    e2_now = np.r_[np.nan, x[:-1] - x[1:] - T * y[1:]]
    e2_next = np.r_[np.nan, x2[:-1] - x2[1:] - T * y2[1:]]
    e2_dot = (e2_next - e2_now) / h
    speed = fb.mode == SPEED
    assert_allclose(e1_dot[speed], -fb.speed_error[speed], rtol=1e-5, atol=1e-4)
    spacing = ~speed
    assert_allclose(e2_dot[spacing], -fb.spacing_error[spacing], rtol=1e-5, atol=1e-4)
    # the branch is the larger error (tie -> speed), the leader always speed
    assert fb.mode[0] == SPEED
    bigger = np.abs(fb.speed_error[1:]) >= np.abs(fb.spacing_error[1:])
    assert np.array_equal(speed[1:], bigger)


def test_per_vehicle_headway_and_gains():
    fb = switched_feedback([130.0, 100.0], [21.0, 20.0], [21.0, 19.5], [0.0, 0.0], np.array([1.0, 1.0]),
                           spacing_gain=2.0)
    assert_allclose(fb.accel[1], (2.0 * 10.0 + 1.0) / 1.0)


@pytest.mark.parametrize("n", [1, 1000])
def test_vectorized_shapes(n):
    x = np.linspace(2000, 0, n)
    fb = switched_feedback(x, np.full(n, 20.0), np.full(n, 20.0), np.zeros(n), 1.0)
    assert fb.accel.shape == (n,) and fb.mode.shape == (n,)


def test_a_single_vehicle_given_as_scalars():
    fb = switched_feedback(100.0, 18.0, 20.0, -0.02, 1.0)
    assert_allclose(fb.accel, [1.64])
    assert fb.mode[0] == SPEED


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=8), min_size=1, max_size=4), st.integers(0, 2 ** 31 - 1),
       st.sampled_from([0.7, 1.0, 1.3]))
def test_chain_feedback_is_switched_feedback_bit_for_bit(sizes, seed, time_headway):
    """Several platoons in one pass of the per-step kernel give exactly what the law gives on each one."""
    from sumo_platoon.control.law import chain_feedback, predecessor_states

    rng = np.random.default_rng(seed)
    parts = []
    for n in sizes:
        x = 1000.0 - np.cumsum(rng.uniform(5.0, 40.0, n))
        y = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(0.0, 25.0, n))
        parts.append((x, y, rng.uniform(5.0, 20.0, n), rng.normal(0.0, 0.02, n)))
    leaders = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    fb, spacing = chain_feedback(*(np.concatenate([p[k] for p in parts]) for k in range(4)), time_headway, leaders)
    alone = [switched_feedback(x, y, v, dv, time_headway, *predecessor_states(x, y)) for x, y, v, dv in parts]
    for k, name in enumerate(fb._fields):
        want = np.concatenate([f[k] for f in alone])
        assert want.dtype == fb[k].dtype and np.array_equal(want, fb[k], equal_nan=True), name
        assert np.array_equal(np.signbit(want), np.signbit(fb[k])), name   # zeros keep their sign too
    x = np.concatenate([p[0] for p in parts])
    gaps = np.concatenate([predecessor_states(p[0], p[1])[0] - p[0] for p in parts])
    assert np.array_equal(spacing, gaps, equal_nan=True) and np.isnan(spacing[leaders]).all() and x.size == spacing.size

"""Delay compensation, the radar filter and the V2V channel (sumo_platoon.control.delay), without SUMO."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from sumo_platoon.control.delay import (SOURCE_NONE, SOURCE_RADAR, SOURCE_V2V, ActuatorModel, DelayPredictor,
                                GilbertElliott, RadarKalman, V2VChannel, delay_steps, replay)

DT = 0.1
HALF_LAG = DT / math.log(2.0)   # tau for which beta = 1 - exp(-dt/tau) = 1/2 exactly


def exact_kalman(n, ballistic=False, range_rate=True):
    """A filter for noiseless sensors (it then trusts every measurement)."""
    return RadarKalman(n, DT, gap_noise=0.0, speed_noise=0.0, jerk_psd=1.0, model_accel_psd=0.0,
                       ballistic=ballistic, range_rate=range_rate)


# --- the pieces ---------------------------------------------------------------

def test_actuator_model_by_hand():
    m = ActuatorModel(DT, HALF_LAG, 2.5, 6.0)
    assert_allclose(m.blend, 0.5)
    # from a = 0: command 3 saturates to 2.5, half of it is reached in one step: 1.25;
    # then command -1: 1.25 + (-1 - 1.25)/2 = 0.125; a braking command -9 saturates to -6
    assert_allclose(m.step(0.0, 3.0), 1.25)
    assert_allclose(m.step(1.25, -1.0), 0.125)
    assert_allclose(m.step(0.0, -9.0), -3.0)
    # holding -1 for three steps from 1.25: -1 + 2.25/8 = -0.71875, as three single steps
    a = 1.25
    for _ in range(3):
        a = m.step(a, -1.0)
    assert_allclose(m.hold(1.25, -1.0, 3), -0.71875)
    assert_allclose(a, -0.71875)
    assert_allclose(m.hold(1.25, -1.0, 0), 1.25)
    assert ActuatorModel(DT, 0.0, np.inf, np.inf).step(0.3, 7.0) == 7.0   # no lag, no limits


def test_replay_by_hand():
    # from x = 0, v = 10 with a = 1 then 2 over two 0.1 s steps:
    # Euler:     v1 = 10.1, x1 = 1.01; v2 = 10.3, x2 = 1.01 + 1.03 = 2.04
    # ballistic: x1 = 0.1*(10 + 10.1)/2 = 1.005, x2 = 1.005 + 0.1*(10.1 + 10.3)/2 = 2.025
    acc = np.array([[1.0], [2.0]])
    x, v = replay([0.0], [10.0], acc, DT, ballistic=False)
    assert_allclose([x[0], v[0]], [2.04, 10.3])
    x, v = replay([0.0], [10.0], acc, DT, ballistic=True)
    assert_allclose([x[0], v[0]], [2.025, 10.3])
    # only the last step (a = 2): v = 10.2, x = 1.0 + 0.01*2 = 1.02; zero steps: unchanged
    x, v = replay([0.0, 5.0], [10.0, 3.0], np.array([[1.0, np.nan], [2.0, np.nan]]), DT, ballistic=False,
                  steps=[1, 0])
    assert_allclose(x, [1.02, 5.0])
    assert_allclose(v, [10.2, 3.0])


def test_delay_steps_rounds_like_the_sensor():
    assert delay_steps(0.3, 0.1) == 3
    assert delay_steps(0.0, 0.1) == 0
    assert delay_steps(0.26, 0.1) == 3
    with pytest.raises(ValueError, match="delay must be >= 0"):
        delay_steps(-0.1, 0.1)


# --- the hand-checked two-vehicle case ------------------------------------------

@pytest.mark.parametrize("with_v2v", [False, True])
def test_two_vehicle_prediction_by_hand(with_v2v):
    """Delay 0.2 s (D = 2), beta = 1/2, limits +2.5/-6, Euler, noiseless sensor.

    Step 0: leader at x = 50 m, 20 m/s; follower at 30 m, 18 m/s; both with a = 0.
    Leader commands 3 (saturates to 2.5) then -1:  a0 = 1.25, a1 = 1.25 + (-1 - 1.25)/2 = 0.125.
    Follower commands 1 then 1:                    a0 = 0.5,  a1 = 0.5 + (1 - 0.5)/2 = 0.75.
    At step 2 the sensor still shows step 0.  Predicted present (x_2 = x_0 + 2*dt*v_0 + dt^2*(2*a0 + a1)):
      follower  x = 30 + 3.6 + 0.01*(1.0 + 0.75)  = 33.6175,   v = 18 + 0.1*(0.5 + 0.75)  = 18.125
      leader    x = 50 + 4.0 + 0.01*(2.5 + 0.125) = 54.02625,  v = 20 + 0.1*(1.25 + 0.125) = 20.1375
    The follower's view of the leader: with V2V (messages of steps 0 and 1 arrived, latency one
    step) exactly the leader's 54.02625 and 20.1375; radar only, the filter has one measurement
    and a_p = 0: x_ahead = 50 + 2*0.1*20 = 54, y_ahead = 20.
    """
    n, idx = 2, np.arange(2)
    channel = V2VChannel(n, DT, rate=10.0, latency=0.1, loss=None) if with_v2v else None
    pred = DelayPredictor(n, 0.2, ActuatorModel(DT, HALF_LAG, 2.5, 6.0), exact_kalman(n), channel)
    measured = (np.array([50.0, 30.0]), np.array([20.0, 18.0]), np.array([np.nan, 50.0]),
                np.array([np.nan, 20.0]))
    commands = [np.array([3.0, 1.0]), np.array([-1.0, 1.0])]
    for k in range(3):
        if channel is not None:
            pred.listen(channel.deliver(k))
        p = pred.predict(idx, *measured)
        if k < 2:
            applied = pred.record(idx, commands[k])
            if channel is not None:
                channel.send(k, idx, commands[k], applied)
    assert_allclose(applied, [0.125, 0.75])
    assert_allclose(p.x, [54.02625, 33.6175], rtol=0, atol=1e-9)
    assert_allclose(p.y, [20.1375, 18.125], rtol=0, atol=1e-9)
    assert np.isnan(p.x_ahead[0]) and np.isnan(p.y_ahead[0])
    if with_v2v:
        assert_allclose([p.x_ahead[1], p.y_ahead[1]], [54.02625, 20.1375], rtol=0, atol=1e-9)
        assert_array_equal(p.source, [SOURCE_NONE, SOURCE_V2V])
    else:
        assert_allclose([p.x_ahead[1], p.y_ahead[1]], [54.0, 20.0], rtol=0, atol=1e-9)
        assert_array_equal(p.source, [SOURCE_NONE, SOURCE_RADAR])


# --- exactness on a simulated platoon --------------------------------------------

class Platoon:
    """A double integrator with saturation and lag per vehicle, moved as SUMO moves it,
    and a sensor that shows the states of D steps ago (the oldest it has at the start)."""

    def __init__(self, x, v, model, steps, ballistic):
        self.x, self.v = np.array(x, float), np.array(v, float)
        self.a = np.zeros(self.x.size)
        self.model, self.steps, self.ballistic = model, steps, ballistic
        self.history = []

    def truth(self, ahead):
        has = ahead >= 0
        xa = np.where(has, self.x[np.maximum(ahead, 0)], np.nan)
        va = np.where(has, self.v[np.maximum(ahead, 0)], np.nan)
        return self.x.copy(), self.v.copy(), xa, va

    def sense(self, idx, ahead):
        self.history.append(self.truth(ahead))
        old = self.history[max(0, len(self.history) - 1 - self.steps)]
        return tuple(a[idx] for a in old)

    def move(self, idx, command):
        self.a[idx] = self.model.step(self.a[idx], command)
        v_new = self.v + self.a * self.model.dt
        dx = 0.5 * (self.v + v_new) if self.ballistic else v_new
        self.x[idx] += dx[idx] * self.model.dt
        self.v[idx] = v_new[idx]


def commands(k, n):
    """Commands [m/s^2] that keep changing and sometimes saturate."""
    t = k * DT
    return np.array([3.0 * np.sin(0.5 * t + i) + (i % 2) * 4.0 * np.cos(0.9 * t) for i in range(n)])


@pytest.mark.parametrize("ballistic", [False, True])
def test_prediction_exact_without_noise(ballistic):
    """Lag 0.5 s, limits +2.5/-6, delay 5 steps: the predicted present is the true present."""
    n, D, idx = 3, 5, np.arange(3)
    model = ActuatorModel(DT, 0.5, 2.5, 6.0)
    plant = Platoon([80.0, 50.0, 20.0], [20.0, 19.0, 21.0], model, D, ballistic)
    channel = V2VChannel(n, DT, rate=10.0, latency=0.1, loss=None)
    pred = DelayPredictor(n, D * DT, model, exact_kalman(n, ballistic), channel)
    radar = DelayPredictor(n, D * DT, model, exact_kalman(n, ballistic))    # no V2V
    ahead = np.array([-1, 0, 1])
    worst = worst_radar_own = worst_radar_ahead = worst_stale = 0.0
    for k in range(300):
        truth = plant.truth(ahead)
        measured = plant.sense(idx, ahead)
        pred.listen(channel.deliver(k))
        p = pred.predict(idx, *measured)
        r = radar.predict(idx, *measured)
        err = np.concatenate([p.x - truth[0], p.y - truth[1], (p.x_ahead - truth[2])[1:],
                              (p.y_ahead - truth[3])[1:]])
        worst = max(worst, np.abs(err).max())
        worst_radar_own = max(worst_radar_own, np.abs(np.r_[r.x - truth[0], r.y - truth[1]]).max())
        worst_radar_ahead = max(worst_radar_ahead, np.abs(r.x_ahead - truth[2])[1:].max())
        worst_stale = max(worst_stale, np.abs(measured[0] - truth[0]).max())
        if k:
            assert_array_equal(p.source, [SOURCE_NONE, SOURCE_V2V, SOURCE_V2V])
        c = commands(k, n)
        a = pred.record(idx, c)
        radar.record(idx, c)
        channel.send(k, idx, c, a)
        plant.move(idx, c)
    assert worst < 1e-9
    assert worst_radar_own < 1e-9          # the own state needs no V2V
    assert worst_radar_ahead > 1e-3        # the predecessor's does, while it keeps changing its command
    assert worst_stale > 5.0               # and the delay matters: 0.5 s at ~20 m/s


def test_a_member_that_leaves_disturbs_nobody():
    """Vehicle 2 (of 0..3) leaves at step 40: 0 and 1 predict exactly as if it had stayed, and
    3, which now follows 1, is exact again once its measurements show the new predecessor."""
    n, D = 4, 3
    model = ActuatorModel(DT, 0.5, 2.5, 6.0)
    runs = {}
    for leaves in (False, True):
        plant = Platoon([90.0, 65.0, 40.0, 15.0], [20.0] * 4, model, D, False)
        channel = V2VChannel(n, DT, rate=10.0, latency=0.1, loss=None)
        pred = DelayPredictor(n, D * DT, model, exact_kalman(n), channel)
        out = []
        for k in range(80):
            gone = leaves and k >= 40
            idx = np.array([0, 1, 3]) if gone else np.arange(4)
            ahead = np.array([-1, 0, 1, 1]) if gone else np.array([-1, 0, 1, 2])
            truth = plant.truth(ahead)
            measured = plant.sense(idx, ahead)
            pred.listen(channel.deliver(k))
            p = pred.predict(idx, *measured)
            out.append((idx, p, tuple(t[idx] for t in truth)))
            c = commands(k, n)[idx]
            channel.send(k, idx, c, pred.record(idx, c))
            plant.move(idx, c)
        runs[leaves] = out
    for (i_stay, p_stay, _), (i_go, p_go, truth) in zip(runs[False], runs[True]):
        assert_array_equal(p_go.x[:2], p_stay.x[:2])
        assert_array_equal(p_go.y_ahead[:2], p_stay.y_ahead[:2])
    for k in range(40 + D + 1, 80):       # the new pair, once the delay line shows it
        idx, p, truth = runs[True][k]
        assert_allclose(p.x_ahead[2], truth[2][2], rtol=0, atol=1e-9)
        assert_allclose(p.y_ahead[2], truth[3][2], rtol=0, atol=1e-9)


# --- the channel ------------------------------------------------------------------

def burst_lengths(lost):
    """Lengths of the runs of True in a boolean sequence."""
    edges = np.diff(np.r_[0, lost.astype(np.int8), 0])
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


def test_gilbert_elliott_loss_rate_and_burst_length():
    links, messages = 4, 60_000
    ge = GilbertElliott.from_loss(links, loss_rate=0.2, burst_length=3.0, seed=11)
    assert_allclose(ge.loss_rate, 0.2)
    lost = np.array([ge.draw(np.arange(links)) for _ in range(messages)])
    assert abs(lost.mean() - 0.2) < 0.01
    bursts = np.concatenate([burst_lengths(lost[:, j]) for j in range(links)])
    assert abs(bursts.mean() - 3.0) < 0.1
    # uncorrelated loss would give bursts of 1/(1 - 0.2) = 1.25 on average
    assert bursts.mean() > 2.5


def test_gilbert_elliott_general_loss_rate():
    # pi_B = 0.05/(0.05 + 0.25) = 1/6: loss = 0.7/6 + 0.02*5/6 = 0.13333
    ge = GilbertElliott(2, p_good_bad=0.05, p_bad_good=0.25, loss_good=0.02, loss_bad=0.7, seed=3)
    assert_allclose(ge.loss_rate, 0.7 / 6 + 0.02 * 5 / 6)
    lost = np.array([ge.draw([0, 1]) for _ in range(60_000)])
    assert abs(lost.mean() - ge.loss_rate) < 0.01


def test_gilbert_elliott_reproducible_and_independent_of_other_links():
    def sequence(seed, idx):
        ge = GilbertElliott.from_loss(3, loss_rate=0.3, burst_length=4.0, seed=seed)
        return np.array([ge.draw(idx)[0] for _ in range(2000)])

    assert_array_equal(sequence(5, [0, 1, 2]), sequence(5, [0, 1, 2]))
    assert not np.array_equal(sequence(5, [0, 1, 2]), sequence(6, [0, 1, 2]))
    assert_array_equal(sequence(5, [0, 1, 2]), sequence(5, [0]))   # link 0 alone: the same losses


def test_gilbert_elliott_refuses_impossible_parameters():
    with pytest.raises(ValueError, match="lengthen the bursts"):
        GilbertElliott.from_loss(1, loss_rate=0.9, burst_length=1.0, seed=0)
    with pytest.raises(ValueError, match="p_bad_good must be > 0"):
        GilbertElliott(1, p_good_bad=0.1, p_bad_good=0.0, loss_good=0.0, loss_bad=1.0, seed=0)


def test_channel_latency_and_rate():
    # 5 Hz at 0.1 s: a message every 2 steps; latency 0.25 s: 3 steps
    ch = V2VChannel(2, DT, rate=5.0, latency=0.25, loss=None)
    assert (ch.period, ch.latency_steps) == (2, 3)
    arrived = {}
    for k in range(12):
        d = ch.deliver(k)
        for s, sender, c in zip(d.send_step, d.sender, d.command):
            arrived.setdefault(k, []).append((int(s), int(sender), float(c)))
        ch.send(k, np.array([0, 1]), np.array([k, -k], float), np.zeros(2))
    assert sorted(arrived) == [3, 5, 7, 9, 11]
    assert arrived[5] == [(2, 0, 2.0), (2, 1, -2.0)]
    # a zero latency still costs one step: all vehicles decide at once
    assert V2VChannel(1, DT, rate=10.0, latency=0.0, loss=None).latency_steps == 1


def test_fallback_to_radar_on_loss_is_reported_and_exact():
    """Every other message lost (p_gb = p_bg = 1): the follower alternates between V2V and the
    radar-only prediction, which is then exactly what a predictor without V2V says."""
    n, idx, D = 2, np.arange(2), 1
    model = ActuatorModel(DT, 0.5, 2.5, 6.0)
    loss = GilbertElliott(n, p_good_bad=1.0, p_bad_good=1.0, loss_good=0.0, loss_bad=1.0, seed=1)
    channel = V2VChannel(n, DT, rate=10.0, latency=0.1, loss=loss)
    kf = dict(gap_noise=0.1, speed_noise=0.05, jerk_psd=1.0, model_accel_psd=1e-3, ballistic=False,
              range_rate=False)
    pred = DelayPredictor(n, D * DT, model, RadarKalman(n, DT, **kf), channel)
    radar = DelayPredictor(n, D * DT, model, RadarKalman(n, DT, **kf))
    plant = Platoon([40.0, 15.0], [20.0, 20.0], model, D, False)
    rng = np.random.default_rng(0)
    ahead = np.array([-1, 0])
    lost_before, sources = None, []
    for k in range(60):
        m = plant.sense(idx, ahead)
        noisy = (m[0], m[1] + 0.05 * rng.standard_normal(2), m[2] + 0.1 * rng.standard_normal(2),
                 m[3] + 0.05 * rng.standard_normal(2))
        pred.listen(channel.deliver(k))
        p, r = pred.predict(idx, *noisy), radar.predict(idx, *noisy)
        if lost_before is not None:
            expected = SOURCE_RADAR if lost_before[0] else SOURCE_V2V
            assert p.source[1] == expected
            if expected == SOURCE_RADAR:
                assert_allclose([p.x_ahead[1], p.y_ahead[1]], [r.x_ahead[1], r.y_ahead[1]], rtol=0, atol=1e-12)
            sources.append(p.source[1])
        c = commands(k, n)
        a = pred.record(idx, c)
        radar.record(idx, c)
        lost_before = channel.send(k, idx, c, a)
        plant.move(idx, c)
    assert SOURCE_RADAR in sources and SOURCE_V2V in sources
    assert_array_equal(np.diff(sources) != 0, True)      # strictly alternating


@pytest.mark.parametrize("delay_steps_", [2, 3])
def test_v2v_only_when_every_message_of_the_window_arrived(delay_steps_):
    """Bursty random loss: the follower uses V2V exactly at the steps where the messages of all
    steps k - D .. k - 1 (those the window replays) arrived, and the radar estimate otherwise."""
    n, idx, D = 2, np.arange(2), delay_steps_
    model = ActuatorModel(DT, 0.5, 2.5, 6.0)
    channel = V2VChannel(n, DT, rate=10.0, latency=0.1,
                         loss=GilbertElliott.from_loss(n, loss_rate=0.3, burst_length=2.0, seed=4))
    pred = DelayPredictor(n, D * DT, model, exact_kalman(n), channel)
    plant = Platoon([40.0, 15.0], [20.0, 20.0], model, D, False)
    ahead = np.array([-1, 0])
    lost = []
    for k in range(300):
        pred.listen(channel.deliver(k))
        p = pred.predict(idx, *plant.sense(idx, ahead))
        window = lost[max(0, k - D):k]
        expected = SOURCE_V2V if k > 0 and not any(window) else SOURCE_RADAR
        assert p.source[1] == expected, k
        c = commands(k, n)
        lost.append(bool(channel.send(k, idx, c, pred.record(idx, c))[0]))
        plant.move(idx, c)
    assert 0.2 < np.mean(lost) < 0.4


# --- the radar filter -------------------------------------------------------------

def simulate_model(kf_args, vehicles, steps, seed, range_rate):
    """Truth drawn from the filter's own model, and its noisy measurements."""
    rng = np.random.default_rng(seed)
    q_j, q_a = kf_args["jerk_psd"], kf_args["model_accel_psd"]
    d, vp, ap, v = np.full(vehicles, 25.0), np.full(vehicles, 20.0), np.zeros(vehicles), np.full(vehicles, 20.0)
    out = []
    for k in range(steps):
        a = 0.5 * np.sin(0.3 * k * DT) * np.ones(vehicles)   # own applied acceleration (known)
        rr = vp - v
        z = (d + kf_args["gap_noise"] * rng.standard_normal(vehicles),
             (rr if range_rate else vp) + kf_args["speed_noise"] * rng.standard_normal(vehicles),
             v + kf_args["speed_noise"] * rng.standard_normal(vehicles))
        out.append((np.stack([d, vp, ap, v], axis=1).copy(), a, z))
        # Euler, as the filter's model: d' = d + dt*(vp - v) + dt^2*(ap - a)
        d = d + DT * (vp - v) + DT * DT * (ap - a)
        vp = vp + DT * ap
        v = v + DT * a + math.sqrt(q_a * DT) * rng.standard_normal(vehicles)
        ap = ap + math.sqrt(q_j * DT) * rng.standard_normal(vehicles)
    return out


@pytest.mark.parametrize("range_rate", [True, False])
def test_kalman_converges_and_beats_the_raw_measurements(range_rate):
    args = dict(gap_noise=0.1, speed_noise=0.05, jerk_psd=0.5, model_accel_psd=1e-3)
    n, steps = 400, 300
    kf = RadarKalman(n, DT, **args, ballistic=False, range_rate=range_rate)
    idx, has = np.arange(n), np.ones(n, dtype=bool)
    data = simulate_model(args, n, steps, seed=2, range_rate=range_rate)
    err, nees, traces, cov = [], [], [], []
    for k, (truth, a, z) in enumerate(data):
        second = z[1] if range_rate else z[1] - z[2]     # the filter takes v_p - v either way
        a_before = data[k - 1][1] if k else a
        kf.step(idx, a_before, z[0], second, z[2], has)
        e = kf.state - truth
        err.append(e)
        nees.append(np.einsum("ni,nij,nj->n", e, np.linalg.inv(kf.cov), e))
        traces.append(np.trace(kf.cov[0]))
        cov.append(kf.cov[0].copy())
    err, nees = np.array(err[100:]), np.array(nees[100:])
    # the covariance settles: the last 50 steps move it by less than 1e-9 of itself
    assert np.max(np.abs(cov[-1] - cov[-50])) < 1e-9 * np.max(np.abs(cov[-1]))
    assert traces[-1] < traces[0]
    assert np.all(np.linalg.eigvalsh(cov[-1]) > 0)
    # every vehicle's filter has the same covariance: it does not depend on the data
    assert_allclose(kf.cov, np.broadcast_to(kf.cov[0], kf.cov.shape), rtol=1e-12, atol=1e-15)
    # consistent: the normalized error squared averages to the state's dimension (4)
    assert 3.7 < nees.mean() < 4.3
    rms = np.sqrt(np.mean(err ** 2, axis=(0, 1)))
    # better than one raw measurement (steady state: gap 0.22-0.26, own speed 0.42, predecessor
    # speed 0.63 (radar: v_m + rr_m has sqrt(2) times the noise) or 0.78 times the raw noise)
    assert rms[0] < 0.35 * args["gap_noise"]
    assert rms[3] < 0.5 * args["speed_noise"]
    raw_vp_std = args["speed_noise"] * (math.sqrt(2.0) if range_rate else 1.0)
    assert rms[1] < 0.85 * raw_vp_std
    assert_allclose(rms, np.sqrt(np.diag(cov[-1])), rtol=0.1)   # as large as it says


def test_kalman_leader_has_no_predecessor_estimate():
    kf = RadarKalman(2, DT, gap_noise=0.1, speed_noise=0.05, jerk_psd=1.0, model_accel_psd=1e-3,
                     ballistic=False, range_rate=True)
    idx, has = np.arange(2), np.array([False, True])
    for _ in range(5000):      # a long run: nothing of the leader's missing predecessor grows
        kf.step(idx, np.zeros(2), np.array([np.nan, 20.0]), np.array([np.nan, 0.0]), np.array([20.0, 20.0]), has)
    est = kf.estimate(idx)
    assert np.isnan(est.gap[0]) and np.isnan(est.accel_ahead[0])
    assert np.isfinite(est.speed).all() and np.isfinite(kf.cov).all()
    assert_allclose(est.speed, 20.0, atol=1e-6)
    assert_allclose(est.gap[1], 20.0, atol=1e-6)


def test_predictor_checks_its_parts():
    model = ActuatorModel(DT, 0.5, 2.5, 6.0)
    with pytest.raises(ValueError, match="one step length"):
        DelayPredictor(2, 0.2, model, RadarKalman(2, 0.05, gap_noise=0.1, speed_noise=0.05, jerk_psd=1.0,
                                                  model_accel_psd=0.0, ballistic=False, range_rate=True))
    with pytest.raises(ValueError, match="max_accel and max_decel must be > 0"):
        ActuatorModel(DT, 0.5, 2.5, -6.0)

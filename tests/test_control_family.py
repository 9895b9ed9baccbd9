"""Decay laws, the generalized feedback and the step-exact solve (pure numpy; SUMO in the last tests)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_platoon.control.law import (LINEAR, SATURATED, SPACING, SPEED, TANH, DecayLaws, StepTargets, decay_flow,
                                  decay_rate, generalized_feedback, step_exact_speeds, switched_feedback)
from sumo_platoon.control.profile import SpeedProfile
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run import run_scenario
from sumo_platoon.io.trajectories import read_trajectories


def hand_solution(law, e, t, k, e0):
    """The decay laws' ODE solved by hand, for e > 0."""
    if law == "linear":
        return e * math.exp(-k * t)
    if law == "tanh":      # d/dt sinh(e/e0) = -k sinh(e/e0)
        return e0 * math.asinh(math.sinh(e / e0) * math.exp(-k * t))
    t1 = (e - e0) / (k * e0) if e > e0 else 0.0   # saturated: straight down at k*e0, then exponential
    return e - k * e0 * t if t <= t1 else min(e, e0) * math.exp(-k * (t - t1))


@pytest.mark.parametrize("law,code", [("linear", LINEAR), ("saturated", SATURATED), ("tanh", TANH)])
def test_decay_flow_is_the_ode_solution(law, code):
    for e, k, e0 in [(3.0, 1.0, 1.0), (0.4, 2.0, 1.0), (5.0, 0.7, 0.5), (-2.0, 1.5, 0.3)]:
        for t in (0.05, 0.5, 2.0):
            want = math.copysign(hand_solution(law, abs(e), t, k, e0), e)
            assert decay_flow(e, t, code, k, e0) == pytest.approx(want, rel=1e-9, abs=1e-12)
    # and it integrates the rate: RK4 with small steps lands on the same value
    e, k, e0, h = 4.0, 1.3, 0.8, 1e-3
    z = e
    for _ in range(1000):
        f = lambda v: float(decay_rate(v, code, k, e0))  # noqa: E731
        a = f(z); b = f(z + h / 2 * a); c = f(z + h / 2 * b); d = f(z + h * c)  # noqa: E702
        z += h / 6 * (a + 2 * b + 2 * c + d)
    assert z == pytest.approx(float(decay_flow(e, 1.0, code, k, e0)), rel=1e-6)


def test_decay_flow_huge_error_and_zero():
    assert decay_flow(1e4, 1.0, TANH, 2.0, 0.01) == pytest.approx(1e4 - 2.0 * 0.01, rel=1e-12)
    assert decay_flow(0.0, 1.0, TANH, 1.0, 1.0) == 0.0


def test_generalized_linear_equals_paper_law():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 500, 6))[::-1]
    y = rng.uniform(5, 25, 6)
    prof = SpeedProfile(np.array([0.0, 300.0]), np.array([20.0, 12.0]))
    ref = switched_feedback(x, y, prof(x), prof.derivative(x), 1.2, speed_gain=1.7, spacing_gain=0.6)
    xa = np.r_[np.nan, x[:-1]]
    ya = np.r_[np.nan, y[:-1]]
    laws = DecayLaws(LINEAR, 1.7, 1.0, LINEAR, 0.6, 1.0)
    got = generalized_feedback(x, y, prof(x), prof.derivative(x), 1.2, xa, ya, laws)
    np.testing.assert_allclose(got.accel, ref.accel, rtol=1e-12)
    np.testing.assert_array_equal(got.mode, ref.mode)


def test_step_exact_lands_on_the_target_euler_and_ballistic():
    prof = SpeedProfile(np.array([0.0, 100.0, 300.0]), np.array([20.0, 20.0, 12.0]))
    x = np.array([120.0, 98.0, 70.0])
    y = np.array([19.0, 20.5, 21.0])
    xa, ya = np.r_[np.nan, x[:-1]], np.r_[np.nan, y[:-1]]
    T, dt = 1.0, 0.2
    mode = np.array([SPEED, SPACING, SPACING])
    t1 = np.array([-0.3, 0.0, 0.0])
    t2 = np.array([0.0, 0.4, -0.2])
    chained = np.array([False, True, True])
    for ballistic in (False, True):
        v = step_exact_speeds(x, y, prof, T, xa, ya, StepTargets(mode, t1, t2), dt, ballistic, 0.0, chained)
        x_new = x + dt * (0.5 * (y + v) if ballistic else v)
        assert v[0] - prof(x_new[0]) == pytest.approx(t1[0], abs=1e-10)
        e2_new = x_new[:-1] - x_new[1:] - T * v[1:]
        np.testing.assert_allclose(e2_new, t2[1:], atol=1e-10)


# --- in SUMO: a two-vehicle platoon, hand-checked ----------------------------

def run_two(write_scenario, tmp_path, controller, perturbation, step=0.05, end=6.0, name="run"):
    path = write_scenario({"simulation": {"step_length": step, "end": end},
                           "platoon": {"vehicles": 2, "perturbations": [perturbation]},
                           "controller": controller, "output": {"parquet": False}}, name=f"{name}.toml")
    summary = run_scenario(load_scenario(path), tmp_path / name, progress=False)
    assert summary["status"] == "completed"
    traj = read_trajectories(tmp_path / name)
    return traj[traj["index"] == 2].reset_index(drop=True)


CASES = [("linear", 1.0, 1.0), ("saturated", 1.5, 0.5), ("tanh", 1.2, 0.7)]


@pytest.mark.parametrize("law,k,e0", CASES)
def test_speed_error_decays_as_its_law_in_sumo(write_scenario, tmp_path, law, k, e0):
    """Vehicle 2 starts 2 m/s too slow, 2 m too close (e1 = -2, e2 = 0): the speed branch acts."""
    dt = 0.05
    v2 = run_two(write_scenario, tmp_path, {"speed_law": law, "speed_gain": k, "speed_scale": e0,
                                            "discretization": "step_exact"},
                 {"vehicle": 2, "dx": 2.0, "dv": -2.0}, dt, name=f"speed_{law}")
    assert v2["mode"].iloc[0] == "speed"
    stay = v2["mode"].eq("speed").cumprod().astype(bool)   # the first stretch in the speed branch
    seg = v2[stay]
    assert len(seg) > 10
    t = seg["time"] - seg["time"].iloc[0]
    want = [-hand_solution(law, -seg["e1"].iloc[0], ti, k, e0) for ti in t]
    np.testing.assert_allclose(seg["e1"], want, atol=1e-6)


@pytest.mark.parametrize("law,k,e0", CASES)
def test_spacing_error_decays_as_its_law_in_sumo(write_scenario, tmp_path, law, k, e0):
    """Vehicle 2 starts 4 m back and 1 m/s slow (e1 = -1, e2 = 5): the spacing branch acts."""
    dt = 0.02
    v2 = run_two(write_scenario, tmp_path, {"spacing_law": law, "spacing_gain": k, "spacing_scale": e0,
                                            "discretization": "step_exact"},
                 {"vehicle": 2, "dx": -4.0, "dv": -1.0}, dt, end=3.0, name=f"spacing_{law}")
    assert v2["mode"].iloc[0] == "spacing"
    seg = v2[v2["mode"].eq("spacing").cumprod().astype(bool)]
    assert len(seg) > 10
    t = seg["time"] - seg["time"].iloc[0]
    want = [hand_solution(law, seg["e2"].iloc[0], ti, k, e0) for ti in t]
    np.testing.assert_allclose(seg["e2"], want, atol=1e-6)


def test_plain_update_follows_the_ode_to_first_order(write_scenario, tmp_path):
    """The plain update v + u*dt: e1 shrinks by 1 - k*dt per step (a first-order error in dt)."""
    dt, k = 0.05, 1.0
    v2 = run_two(write_scenario, tmp_path, {}, {"vehicle": 2, "dx": 2.0, "dv": -2.0}, dt, name="plain")
    seg = v2[v2["mode"].eq("speed").cumprod().astype(bool)]
    ratio = seg["e1"].to_numpy()[1:] / seg["e1"].to_numpy()[:-1]
    np.testing.assert_allclose(ratio, 1 - k * dt, atol=1e-9)
    assert abs(ratio[0] - math.exp(-k * dt)) > 1e-3


def test_steady_state_flow_follows_the_policy():
    from sumo_platoon.control.theorem import steady_density, steady_flow

    def steady_state(v, T, offset=0.0):
        return steady_flow(v, T, offset), steady_density(v, T, offset)

    q, k = steady_state([20.0, 10.0], 1.0)
    np.testing.assert_allclose(q * 3600, [3600, 3600])
    np.testing.assert_allclose(k * 1000, [50, 100])
    q, k = steady_state([20.0, 10.0], 1.0, offset=5.0 + 2.0)   # length 5 m, s0 = 2 m
    np.testing.assert_allclose(q * 3600, [3600 * 20 / 27, 3600 * 10 / 17])
    np.testing.assert_allclose(q, k * np.array([20.0, 10.0]))


@pytest.mark.parametrize("code", [LINEAR, SATURATED, TANH])
def test_one_law_for_every_vehicle_gives_the_numbers_of_a_law_per_vehicle(code):
    e = np.array([-30.0, -2.5, -0.1, 0.0, 0.3, 4.0, 80.0, np.nan])
    k, e0 = np.linspace(0.5, 2.0, e.size), 2.0
    one, each = decay_rate(e, code, k, e0), decay_rate(e, np.full(e.size, code), k, e0)
    assert np.array_equal(one, each, equal_nan=True)

"""The paper's switched state feedback, as a pure vectorized function.

Arefizadeh, Talebpour, Zelenko, "Platooning in the Presence of a Speed Drop:
A Generalized Control Model", eq. (1), (3), (4).  Vehicles are ordered leader
first; vehicle ``i`` follows vehicle ``i - 1``.  Positions are route
coordinates of the front bumper [m], speeds [m/s], accelerations [m/s^2].

No SUMO import here: the law is tested and reused without a simulator.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Active branch codes returned in :attr:`Feedback.mode`.
SPEED = 0
SPACING = 1
#: Code of a vehicle driven by SUMO's own car-following model (nothing commanded).
SUMO_DRIVEN = 2
#: Display codes of sumo-gui's colours, never returned by a law: a member with nothing ahead to
#: follow (the leader), and one whose command a speed cap (safety, lane move) lowered.
LEADER = 3
CAPPED = 4
#: Name of each code (the ``mode`` column of the trajectories holds the first three).
MODE_NAMES = np.array(["speed", "spacing", "sumo", "leader", "capped"])


class Feedback(NamedTuple):
    """Result of :func:`switched_feedback`, one entry per vehicle.

    Attributes
    ----------
    accel : ndarray
        Commanded acceleration u_i [m/s^2].
    mode : ndarray of int8
        Active branch: :data:`SPEED` (|e1| >= |e2|, or no vehicle ahead) or
        :data:`SPACING`.
    speed_error : ndarray
        e1_i = y_i - v_d(x_i) [m/s].
    spacing_error : ndarray
        e2_i = x_{i-1} - x_i - T*y_i [m]; NaN for a vehicle with nothing ahead.
    """

    accel: np.ndarray
    mode: np.ndarray
    speed_error: np.ndarray
    spacing_error: np.ndarray


def predecessor_states(x, y):
    """Position and speed of the vehicle ahead, NaN for the leader.

    Parameters
    ----------
    x, y : array_like
        Route positions [m] and speeds [m/s] ordered leader first.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))   # a lone scalar vehicle is a platoon of one
    y = np.atleast_1d(np.asarray(y, dtype=float))
    if x.size == 0:
        return x.copy(), y.copy()
    return np.concatenate((_NAN, x[:-1])), np.concatenate((_NAN, y[:-1]))


_NAN = np.array([np.nan])


def switched_feedback(x, y, v_d, dv_d, time_headway, x_ahead=None, y_ahead=None,
                      speed_gain=1.0, spacing_gain=1.0):
    """Switched feedback of the paper, eq. (1), for a whole platoon at once.

    With ``e1 = y - v_d(x)`` and ``e2 = x_ahead - x - T*y``:

    * if ``|e1| >= |e2|`` (a tie goes to the speed branch, as in eq. 1) or the
      vehicle has nothing ahead (the leader): ``u = y*v_d'(x) - k1*e1``,
      so that ``de1/dt = -k1*e1``;
    * otherwise: ``u = (k2*e2 + y_ahead - y) / T``, so that ``de2/dt = -k2*e2``.

    The paper's law is ``k1 = k2 = 1``.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Route positions [m] and speeds [m/s], leader first.
    v_d, dv_d : array_like, shape (n,)
        Desired speed v_d(x_i) [m/s] and its derivative v_d'(x_i) [1/s].
    time_headway : float or array_like
        Constant time headway T [s] (scalar or per vehicle).
    x_ahead, y_ahead : array_like, optional
        Position and speed of the vehicle each one follows; NaN where there is
        none.  By default the previous entry of ``x``/``y`` (the platoon order).
    speed_gain, spacing_gain : float or array_like
        Decay rates k1, k2 [1/s] of the two errors (the paper's law: 1).

    Returns
    -------
    Feedback
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    v_d = np.asarray(v_d, dtype=float)
    dv_d = np.asarray(dv_d, dtype=float)
    T = np.asarray(time_headway, dtype=float)
    if x_ahead is None or y_ahead is None:
        x_ahead, y_ahead = predecessor_states(x, y)
    else:
        x_ahead = np.asarray(x_ahead, dtype=float)
        y_ahead = np.asarray(y_ahead, dtype=float)

    e1 = y - v_d
    e2 = x_ahead - x - T * y
    # a NaN e2 (nothing ahead) compares False: the speed branch
    use_spacing = np.abs(e1) < np.abs(e2)

    # unit gains (the paper's) skip their products: k*e == e exactly for k = 1
    u_speed = y * dv_d - (e1 if _is_one(speed_gain) else speed_gain * e1)
    # NaN operands (nothing ahead) raise no floating-point warning; only T = 0 could
    u_spacing = ((e2 if _is_one(spacing_gain) else spacing_gain * e2) + y_ahead - y) / T
    accel = np.where(use_spacing, u_spacing, u_speed)
    mode = use_spacing.view(np.int8)
    return Feedback(accel, mode, e1, e2)


def _is_one(k) -> bool:
    return isinstance(k, (int, float)) and k == 1


def chain_feedback(x, y, v_d, dv_d, time_headway, leaders=(0,)) -> tuple[Feedback, np.ndarray]:
    """:func:`switched_feedback` with unit gains for platoons in platoon order, in one pass.

    The arrays hold one or several platoons one after another, each leader
    first; every vehicle follows the one before it except at ``leaders``
    (the positions where a platoon begins: nothing ahead).  The result is
    bit for bit that of :func:`switched_feedback` on each platoon with
    :func:`predecessor_states`, in half the array operations: no arrays of
    the vehicles ahead are built, the spacing comes from shifted views.
    This is the per-step kernel of the controller.

    Parameters
    ----------
    x, y, v_d, dv_d : ndarray of float, shape (n,)
        Route positions [m], speeds [m/s], v_d(x) [m/s], v_d'(x) [1/s].
    time_headway : float or ndarray
        T [s], scalar or per vehicle.
    leaders : sequence of int
        Array positions of the platoons' leaders (0 must be one of them when n > 0).

    Returns
    -------
    Feedback, ndarray
        The feedback, and the spacing ``x_ahead - x`` [m] (NaN at the leaders).
    """
    n = x.size
    spacing = np.empty(n)
    np.subtract(x[:-1], x[1:], out=spacing[1:])
    if n:
        spacing[leaders] = np.nan
    e1 = y - v_d
    e2 = spacing - time_headway * y
    use_spacing = np.abs(e1) < np.abs(e2)
    u_speed = y * dv_d
    u_speed -= e1
    u_spacing = np.empty(n)
    np.add(e2[1:], y[:-1], out=u_spacing[1:])   # e2 + y_ahead; NaN at every leader, whatever is before it
    u_spacing[:1] = np.nan
    u_spacing -= y
    u_spacing /= time_headway
    accel = np.where(use_spacing, u_spacing, u_speed)
    return Feedback(accel, use_spacing.view(np.int8), e1, e2), spacing


# --- the generalized family (the paper's Remark after the theorem) -----------
#
# Each error obeys its own decay law e' = g(e).  Every law here is written with
# a rate k [1/s] that holds for small errors (g(e) = -k*e near 0), and the
# bounded laws with a scale e0 (m/s for e1, m for e2) beyond which the rate of
# change saturates at k*e0.  All of them are odd, strictly decreasing through
# 0 and globally asymptotically stable, as the Remark asks.

#: Decay-law codes, in the order of :data:`DECAY_LAWS`.
LINEAR, SATURATED, TANH = 0, 1, 2
DECAY_LAWS = ("linear", "saturated", "tanh")


def decay_rate(e, law, k, e0):
    """de/dt = g(e) of a decay law, elementwise.

    Parameters
    ----------
    e : array_like
        Error (m/s or m).
    law : array_like of int
        :data:`LINEAR` (``-k*e``), :data:`SATURATED` (``-k*clip(e, -e0, e0)``)
        or :data:`TANH` (``-k*e0*tanh(e/e0)``).
    k : array_like
        Small-error rate [1/s], > 0.
    e0 : array_like
        Saturation scale of the bounded laws (same unit as e), > 0.
    """
    e = np.asarray(e, dtype=float)
    law = np.asarray(law)
    k = np.asarray(k, dtype=float)
    e0 = np.asarray(e0, dtype=float)
    if np.all(law == LINEAR):
        return -k * e
    if law.ndim == 0:   # one law for every vehicle: only its own branch (the same numbers as the np.where below)
        if law == SATURATED:
            return -k * np.clip(e, -e0, e0)
        with np.errstate(invalid="ignore"):
            return -k * e0 * np.tanh(e / e0)
    with np.errstate(invalid="ignore"):
        return np.where(law == LINEAR, -k * e,
                        np.where(law == SATURATED, -k * np.clip(e, -e0, e0), -k * e0 * np.tanh(e / e0)))


def decay_flow(e, dt, law, k, e0):
    """The exact solution e(t + dt) of e' = g(e) from e(t) = ``e``, elementwise.

    linear: ``e*exp(-k*dt)``; saturated: a straight line at rate k*e0 down to
    |e| = e0, then exponential; tanh: ``sinh(e/e0)`` decays like exp(-k*t).
    """
    e = np.asarray(e, dtype=float)
    law = np.asarray(law)
    k = np.asarray(k, dtype=float)
    e0 = np.asarray(e0, dtype=float)
    if np.all(law == LINEAR):
        return e * np.exp(-k * dt)
    z = np.abs(e)
    sign = np.sign(e)
    lin = z * np.exp(-k * dt)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # saturated: time to come down to e0, then the linear law
        t1 = np.where(z > e0, (z - e0) / (k * e0), 0.0)
        sat = np.where(dt <= t1, z - k * e0 * dt, np.minimum(z, e0) * np.exp(-k * (dt - t1)))
        # tanh: asinh(sinh(z/e0)*exp(-k*dt)), in the log domain for large z/e0
        s = z / e0
        log_w = np.where(s > 20.0, s - np.log(2.0), np.log(np.sinh(np.minimum(s, 20.0)))) - k * dt
        s_new = np.where(log_w > 20.0, log_w + np.log(2.0), np.arcsinh(np.exp(np.minimum(log_w, 20.0))))
        tanh = e0 * s_new
    out = np.where(law == LINEAR, lin, np.where(law == SATURATED, sat, tanh))
    return sign * np.where(z > 0, out, 0.0)


def delta(speed_error, spacing_error):
    """delta = max(|e1|, |e2|), the quantity Lemma 1 says decays like exp(-t).

    A missing e2 (NaN: nothing ahead, the leader) counts as 0.  Elementwise on
    arrays of any shape.
    """
    e2 = np.nan_to_num(np.asarray(spacing_error, dtype=float), nan=0.0)
    return np.fmax(np.abs(np.asarray(speed_error, dtype=float)), np.abs(e2))


def spacing_error(x, y, x_ahead, time_headway, offset=0.0):
    """e2 = x_ahead - x - offset - T*y [m]; NaN where there is nothing ahead.

    ``offset`` is 0 for the paper's front-to-front policy and
    ``length_ahead + s0`` for a bumper-to-bumper gap with standstill distance s0.
    """
    return np.asarray(x_ahead, dtype=float) - x - offset - np.asarray(time_headway, dtype=float) * y


def closer_than_headway(x, y, x_ahead, time_headway, offset=0.0):
    """True where what is ahead is closer than the time headway keeps (e2 < 0; False where nothing is ahead).

    A vehicle that is not a platoon member is followed only then: a head of the automated traffic, and a
    platoon member whose radar sees a stranger.  Otherwise the law would chase anything within the sensor's
    range with u = e2/T, for instance 118 m/s^2 towards a car 150 m ahead.
    """
    with np.errstate(invalid="ignore"):
        return spacing_error(x, y, x_ahead, time_headway, offset) < 0


class DecayLaws(NamedTuple):
    """The decay laws g1 of e1 and g2 of e2: codes of :data:`DECAY_LAWS`, gains k [1/s] and scales e0 (m/s for
    the speed law, m for the spacing law); each one number or one per vehicle.  ``DecayLaws()`` is the paper's."""

    speed_law: object = LINEAR
    speed_gain: object = 1.0
    speed_scale: object = 1.0
    spacing_law: object = LINEAR
    spacing_gain: object = 1.0
    spacing_scale: object = 1.0


def generalized_feedback(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, laws: DecayLaws = DecayLaws(),
                         offset=0.0):
    """The switched feedback with decay laws g1, g2 (``laws``) and a spacing offset.

    Same switch as :func:`switched_feedback` (speed branch when |e1| >= |e2|
    or nothing ahead), with

    * speed branch:   ``u = y*v_d'(x) + g1(e1)``     so that ``e1' = g1(e1)``;
    * spacing branch: ``u = (y_ahead - y - g2(e2)) / T``  so that ``e2' = g2(e2)``,

    where ``e2 = x_ahead - x - offset - T*y``.  The laws' settings may be per vehicle (arrays).  With
    ``DecayLaws()`` and offset 0 it is the paper's law (use :func:`switched_feedback` for bit-identical
    results).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    T = np.asarray(time_headway, dtype=float)
    e1 = y - np.asarray(v_d, dtype=float)
    e2 = spacing_error(x, y, x_ahead, T, offset)
    has_ahead = ~np.isnan(e2)
    e2_or_0 = np.where(has_ahead, e2, 0.0)
    use_spacing = has_ahead & (np.abs(e1) < np.abs(e2_or_0))
    u_speed = y * np.asarray(dv_d, dtype=float) + decay_rate(e1, laws.speed_law, laws.speed_gain, laws.speed_scale)
    with np.errstate(invalid="ignore"):
        u_spacing = (np.asarray(y_ahead, dtype=float) - y
                     - decay_rate(e2_or_0, laws.spacing_law, laws.spacing_gain, laws.spacing_scale)) / T
    accel = np.where(use_spacing, u_spacing, u_speed)
    return Feedback(accel, use_spacing.astype(np.int8), e1, e2)


#: The step-exact solve's tolerance [m/s] and most iterations.
STEP_EXACT_TOL, STEP_EXACT_ITERATIONS = 1e-12, 200


class StepTargets(NamedTuple):
    """What :func:`step_exact_speeds` solves for: each vehicle's active branch (:data:`SPEED` / :data:`SPACING`)
    and the error it must reach after the step, e1 [m/s] on the speed branch, e2 [m] on the spacing branch."""

    mode: object
    speed_error: object
    spacing_error: object


def step_exact_speeds(x, y, profile, time_headway, x_ahead, y_ahead, targets: StepTargets, dt, ballistic=False,
                      offset=0.0, chained=None, guess=None):
    """Speeds for the next step that put the active error exactly on its target.

    SUMO moves a vehicle commanded to speed v by ``x += v*dt`` (Euler) or
    ``x += (y + v)/2*dt`` (ballistic).  This solves, per vehicle,

    * speed branch:   ``v - v_d(x_new(v)) = target1``;
    * spacing branch: ``x_ahead_new - x_new(v) - offset - T*v = target2``,

    where ``x_ahead_new`` moves with the new speed of the vehicle ahead when it
    is the previous entry (``chained``), else with its current speed.  Both
    maps are contractions (factor T*M... and dt/(T + dt)), solved by
    fixed-point iteration on whole arrays.

    Parameters
    ----------
    profile : callable
        v_d(x) on arrays.
    targets : StepTargets
        Active branch per vehicle, and the error its active branch must reach after the step.
    chained : array_like of bool, optional
        True where the vehicle ahead is entry i - 1 of these arrays.
    guess : array_like, optional
        Starting point of the iteration (default: the current speeds).

    Returns
    -------
    ndarray
        Speed to command [m/s] (may be negative: the caller clips).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    T = np.asarray(time_headway, dtype=float)
    mode, target1, target2 = targets
    spacing = np.asarray(mode) == SPACING
    w_old = 0.5 if ballistic else 0.0    # weight of the old speed in the position update
    w_new = 1.0 - w_old
    if chained is None:
        chained = np.zeros(x.size, dtype=bool)
    chained = np.asarray(chained, dtype=bool) & spacing
    x_a = np.where(spacing, x_ahead, 0.0)
    y_a = np.where(spacing, y_ahead, 0.0)
    # the spacing branch, solved for v: linear in v and in the leader's new speed
    sp_const = x_a + w_old * y_a * dt - x - w_old * y * dt - offset - np.where(spacing, target2, 0.0)
    sp_denom = T + w_new * dt
    v = y.copy() if guess is None else np.asarray(guess, dtype=float).copy()
    for _ in range(STEP_EXACT_ITERATIONS):
        v_ahead = y_a.copy()
        v_ahead[1:] = np.where(chained[1:], v[:-1], y_a[1:])
        v_sp = (sp_const + w_new * dt * v_ahead) / sp_denom
        v_speed = target1 + profile(x + dt * (w_old * y + w_new * v))
        new = np.where(spacing, v_sp, v_speed)
        done = np.max(np.abs(new - v), initial=0.0) < STEP_EXACT_TOL
        v = new
        if done:
            break
    return v

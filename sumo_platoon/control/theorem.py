"""The theorem's hypotheses and guarantees as numbers (pure numpy/pandas).

Theorem (Arefizadeh, Talebpour, Zelenko), for the switched feedback (1):

1. if v_d is Lipschitz with constant M < 1/T, the target curve Gamma* is
   globally asymptotically stable and (Lemma 1) every
   delta_i = max(|e1_i|, |e2_i|) decays like delta_i(t0)*exp(-(t - t0));
2. no collision (x_{i-1} - x_i > 0) if inf v_d > 0 and
   dist(initial state, Gamma*) <= T*inf(v_d) / (max(2+T, 1+M)*(1+T));
3. the control is bounded: eq. (18) in the speed branch,
   |u_i| <= (sup v_d + delta_i(t0))*sup|v_d'| + delta_i(t0), and eq. (20) in the
   spacing branch, |u_i| <= (2*sup v_d + 2*delta_i(t0) + delta_{i-1}(t0))/T.

With the decay laws of the Remark (|g(e)| <= k*|e| for every law here) the
same proofs give eq. (18) with k1*delta_i(t0) as the last term and eq. (20)
with (1 + k2)*delta_i(t0) in place of 2*delta_i(t0).

The standstill spacing policy (e2 = x_{i-1} - x_i - c - T*y_i with c =
length + s0) is outside the theorem where v_d has a slope: on Gamma* the
speed branch gives de2/dt = v_d(x_{i-1}) - v_d(x_i) - T*y_i*v_d'(x_i) =
M*c on a ramp of slope M, so Gamma* is not invariant and each follower adds
its own M*c to the errors it inherits.  Only c = 0 (the paper's policy) is
consistent on a linear ramp.  The figures below are still computed for it,
with s0 + T*inf(v_d) in the numerator of item 2, and a warning is given.

:func:`assess` evaluates all of this for a platoon's initial state before a
run and lists every guarantee that does not hold;
:func:`sumo_platoon.analysis.theorem.observed` puts a run's figures beside
each bound.  :func:`steady_flow` and :func:`steady_density` are the Remark's
steady state on Gamma*.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .law import delta
from .options import ControlOptions
from .profile import SpeedProfile
from .target import target_curve


def distance_to_target(profile: SpeedProfile, x, y, time_headway: float, offset: float = 0.0) -> float:
    """Euclidean distance in R^2n from the state (x, y) to Gamma*.

    Gamma* is a curve parameterized by the leader's position; the nearest
    point lies within the distance to the point with the same leader
    position, so a bracketed grid search refined three times finds it.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size

    def dist(c):
        gx, gy = target_curve(profile, c, n, time_headway, offset)
        return np.sqrt(np.sum((gx - x) ** 2 + (gy - y) ** 2, axis=1))

    best = float(dist(x[0])[0])
    lo, hi = x[0] - best, x[0] + best
    for _ in range(4):
        if hi <= lo:
            break
        grid = np.linspace(lo, hi, 41)
        d = dist(grid)
        j = int(np.argmin(d))
        best = min(best, float(d[j]))
        step = grid[1] - grid[0]
        lo, hi = grid[j] - step, grid[j] + step
    return best


def deltas(profile: SpeedProfile, x, y, time_headway: float, offset: float = 0.0) -> np.ndarray:
    """delta_i = max(|e1_i|, |e2_i|) of a state (the leader has only e1)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    e2 = np.full(x.shape, np.nan)
    e2[1:] = x[:-1] - x[1:] - offset - time_headway * y[1:]
    return delta(y - profile(x), e2)


def control_bound(delta0, v_sup: float, dv_sup: float, time_headway: float, speed_gain=1.0,
                  spacing_gain=1.0) -> np.ndarray:
    """The theorem's bound on |u_i| [m/s^2] per vehicle, eq. (18) and (20) with gains.

    ``delta0`` are the initial delta_i, leader first; the leader only has the
    speed branch.  ``speed_gain``, ``spacing_gain`` are k1, k2 [1/s] (scalars
    or per vehicle).
    """
    d = np.asarray(delta0, dtype=float)
    k1 = np.broadcast_to(np.asarray(speed_gain, dtype=float), d.shape)
    k2 = np.broadcast_to(np.asarray(spacing_gain, dtype=float), d.shape)
    speed = (v_sup + d) * dv_sup + k1 * d                       # eq. (18)
    spacing = np.full_like(d, -np.inf)
    spacing[1:] = (2 * v_sup + (1 + k2[1:]) * d[1:] + d[:-1]) / time_headway   # eq. (20)
    return np.maximum(speed, spacing)


@dataclass
class Guarantees:
    """The theorem's hypotheses and bounds for one scenario, and what breaks them."""

    time_headway: float             # T [s]
    lipschitz: float                # M [1/s]
    v_inf: float                    # inf v_d [m/s]
    v_sup: float                    # sup v_d [m/s]
    distance: float                 # dist(initial state, Gamma*) [m, m/s mixed as in the paper]
    noncollision_bound: float       # T*inf v_d / (max(2+T, 1+M)(1+T)) (+ s0 in the numerator) [m]
    max_delta0: float               # E(Q0) = max_i delta_i(t0)
    delta_bound: float              # the proof's sharper condition: E(Q0) < T*inf v_d/(1+T)
    spacing_floor: float            # guaranteed min of x_{i-1} - x_i - offset: T*inf v_d - (1+T)*E(Q0) [m]
    control_bound: float            # max_i of eq. (18)/(20) [m/s^2]
    spacing_offset: float = 0.0     # length + s0 (standstill policy) or 0 [m]
    contact_floor: float = 0.0      # the spacing below which SUMO reports a contact [m]
    warnings: list = field(default_factory=list)   # guarantees that do not hold
    notes: list = field(default_factory=list)      # approximations that weaken them

    def as_dict(self) -> dict:
        return asdict(self)


def assess(profile: SpeedProfile, x0, y0, time_headway: float, vehicle_length: float,
           options: ControlOptions, step_length: float) -> Guarantees:
    """The theorem's figures for one platoon's initial state and the guarantees that fail.

    Parameters
    ----------
    profile : SpeedProfile
        v_d(x) along the platoon's route.
    x0, y0 : array_like
        Initial positions [m] and speeds [m/s], leader first.
    time_headway, vehicle_length : float
        T [s] and L [m].
    options : ControlOptions
        The law's settings (gains, spacing policy, actuator and sensor models).
    step_length : float
        SUMO's step dt [s].
    """
    T = float(time_headway)
    length = float(vehicle_length)
    dt = float(step_length)
    prof = profile
    offset = options.spacing_offset(length)
    x0, y0 = np.asarray(x0, dtype=float), np.asarray(y0, dtype=float)
    M, v_inf, v_sup = prof.lipschitz, prof.v_min, prof.v_max
    s0 = options.standstill_distance if options.standstill else 0.0
    dist = distance_to_target(prof, x0, y0, T, offset)
    bound = (s0 + T * v_inf) / (max(2 + T, 1 + M) * (1 + T))
    d0 = deltas(prof, x0, y0, T, offset)
    E0 = float(d0.max())
    u_bound = float(control_bound(d0, v_sup, M, T, options.speed_gain, options.spacing_gain).max())
    # x_{i-1} - x_i - offset = T*v_d(x_i) + T*e1 + e2 >= T*inf v_d - (1+T)*E0, while delta never grows
    floor = s0 + T * v_inf - (1 + T) * E0
    contact = length - offset   # spacing minus offset at which the bumpers touch (paper policy: L)
    g = Guarantees(T, M, v_inf, v_sup, dist, bound, E0, (s0 + T * v_inf) / (1 + T), floor, u_bound,
                   offset, contact)
    w = g.warnings
    if not M < 1 / T:
        w.append(f"M = {M:.4g} 1/s is not below 1/T = {1 / T:.4g} 1/s: no guarantee of the theorem holds")
    if not v_inf > 0:
        w.append("inf v_d = 0: the non-collision guarantee (item 2) does not hold")
    if dist > bound:
        w.append(f"the initial state is {dist:.4g} from the target curve, beyond the non-collision bound "
                 f"{bound:.4g} (item 2): the theorem does not promise that no collision happens")
    if not options.standstill and floor > 0 and floor < length:
        w.append(f"item 2 keeps fronts {floor:.3g} m apart, less than the vehicle length {length:g} m: "
                 "bumpers may touch in SUMO even inside the bound (use spacing_policy = \"standstill\")")
    if options.standstill and M > 0:
        w.append(f"standstill spacing policy on a profile with slope M = {M:.4g} 1/s: the target curve is not "
                 f"invariant (each follower's spacing error is driven at M*(length + s0) = {M * offset:.3g} m/s "
                 "on a ramp) and the errors add along the platoon; items 1-3 do not hold")
    if np.isfinite(options.max_accel) or np.isfinite(options.max_decel):
        if u_bound > min(options.max_accel, options.max_decel):
            w.append(f"the control bound {u_bound:.3g} m/s^2 (item 3) exceeds the actuator limits "
                     f"[-{options.max_decel:g}, {options.max_accel:g}] m/s^2: where the command saturates, "
                     "the exp(-t) decay (item 1) and the non-collision argument (item 2) do not hold")
    if options.lag > 0:
        w.append(f"actuator lag tau = {options.lag:g} s: the model is no longer the double integrator of "
                 "the theorem; decay and non-collision are not guaranteed")
    if not options.senses_exactly:
        w.append("sensor noise or delay: the law acts on measured, not true, errors; the errors decay only "
                 "to the noise level and the delay can destabilize")
    if not options.step_exact and dt * max(1.0, float(np.max(options.spacing_gain))) > 0.05:
        g.notes.append(f"step {dt:g} s with the plain update: each step shrinks the active error by about "
                 f"1 - k*dt - k*dt^2/T instead of exp(-k*dt); Lemma 1 holds only approximately")
    return g


def steady_spacing(v, time_headway: float, offset: float = 0.0):
    """Front-to-front spacing [m] on Gamma* at speed v [m/s]: offset + T*v.

    ``offset`` is 0 for the paper's policy (the vehicle length lies inside
    T*v) and length + s0 for the standstill policy (a bumper gap s0 + T*v).
    """
    return offset + float(time_headway) * np.asarray(v, dtype=float)


def steady_flow(v, time_headway: float, offset: float = 0.0):
    """Flow q = v / s(v) [veh/s] on Gamma*: 1/T for the paper's policy, lower where v is low otherwise.

    With offset 0 the limit at v = 0 is 1/T, which is returned there.
    """
    v = np.asarray(v, dtype=float)
    s = steady_spacing(v, time_headway, offset)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, v / np.where(s > 0, s, 1.0), 1.0 / time_headway)


def steady_density(v, time_headway: float, offset: float = 0.0):
    """Density k = 1 / s(v) [veh/m] on Gamma*: 1/(T v) for the paper's policy (q = k v)."""
    s = steady_spacing(v, time_headway, offset)
    with np.errstate(divide="ignore"):
        return 1.0 / s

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

:func:`assess` evaluates all of this for a prepared scenario before a run and
lists every guarantee that does not hold; :func:`observed` puts a run's
figures beside each bound.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .profile import SpeedProfile


def target_curve(profile: SpeedProfile, x1, n: int, time_headway: float, offset: float = 0.0):
    """Points of Gamma* with the leader at ``x1`` (one row per value of ``x1``).

    Each follower solves x_i = x_{i-1} - offset - T*v_d(x_i) (a contraction
    for T*M < 1), vectorized over the leader positions.
    """
    x1 = np.atleast_1d(np.asarray(x1, dtype=float))
    T = float(time_headway)
    x = np.empty((x1.size, n))
    x[:, 0] = x1
    for i in range(1, n):
        xi = x[:, i - 1] - offset - T * profile(x[:, i - 1])
        for _ in range(200):
            new = x[:, i - 1] - offset - T * profile(xi)
            done = np.max(np.abs(new - xi)) < 1e-10
            xi = new
            if done:
                break
        x[:, i] = xi
    return x, profile(x)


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
    e1 = np.abs(y - profile(x))
    e2 = np.zeros_like(x)
    e2[1:] = np.abs(x[:-1] - x[1:] - offset - time_headway * y[1:])
    return np.maximum(e1, e2)


def control_bound(delta0, v_sup: float, dv_sup: float, time_headway: float, k1=1.0, k2=1.0) -> np.ndarray:
    """The theorem's bound on |u_i| [m/s^2] per vehicle, eq. (18) and (20) with gains.

    ``delta0`` are the initial delta_i, leader first; the leader only has the
    speed branch.
    """
    d = np.asarray(delta0, dtype=float)
    k1 = np.broadcast_to(np.asarray(k1, dtype=float), d.shape)
    k2 = np.broadcast_to(np.asarray(k2, dtype=float), d.shape)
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


def assess(prepared, options, platoon=None, step_length: float | None = None) -> Guarantees:
    """The theorem's figures for one platoon of a prepared scenario and the guarantees that fail.

    Parameters
    ----------
    prepared : simulation.Prepared
        The scenario, its profile and initial state.
    options : actuation.ControlOptions
    platoon : simulation.PreparedPlatoon, optional
        The platoon (its table, profile and initial state); default the first.
    """
    sc = prepared.scenario
    if platoon is None and getattr(prepared, "platoons", None):
        platoon = prepared.platoons[0]
    pl = platoon.config if platoon is not None else sc["platoon"]
    T = float(pl["time_headway"])
    length = float(pl["vehicle_length"])
    dt = float(sc["simulation"]["step_length"]) if step_length is None else step_length
    src = platoon if platoon is not None else prepared
    prof = src.profile
    offset = options.spacing_offset(length)
    x0, y0 = src.x0, src.y0
    M, v_inf, v_sup = prof.lipschitz, prof.v_min, prof.v_max
    s0 = options.s0 if options.standstill else 0.0
    dist = distance_to_target(prof, x0, y0, T, offset)
    bound = (s0 + T * v_inf) / (max(2 + T, 1 + M) * (1 + T))
    d0 = deltas(prof, x0, y0, T, offset)
    E0 = float(d0.max())
    u_bound = float(control_bound(d0, v_sup, M, T, options.k1, options.k2).max())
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
                 f"{bound:.4g} (item 2): no collision is not guaranteed")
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
    if not options.step_exact and dt * max(1.0, float(np.max(options.k2))) > 0.05:
        g.notes.append(f"step {dt:g} s with the plain update: each step shrinks the active error by about "
                 f"1 - k*dt - k*dt^2/T instead of exp(-k*dt); Lemma 1 holds only approximately")
    return g


def _error_chunks(out_dir: Path):
    """The logged (e1, e2) columns in chunks, so memory stays flat on long runs."""
    pq = out_dir / "trajectories.parquet"
    if pq.is_file():
        import pyarrow.parquet as papq

        for batch in papq.ParquetFile(pq).iter_batches(batch_size=200_000, columns=["e1", "e2"]):
            yield batch.column("e1").to_numpy(zero_copy_only=False), batch.column("e2").to_numpy(zero_copy_only=False)
        return
    csv = out_dir / "trajectories.csv"
    if csv.is_file():
        for chunk in pd.read_csv(csv, usecols=["e1", "e2"], chunksize=200_000):
            yield chunk["e1"].to_numpy(), chunk["e2"].to_numpy()


def max_logged_delta(out_dir: Path) -> float | None:
    """Largest delta = max(|e1|, |e2|) over the logged trajectories (None: nothing logged)."""
    best = None
    for e1, e2 in _error_chunks(Path(out_dir)):
        if len(e1):
            m = float(np.max(np.fmax(np.abs(e1), np.abs(np.nan_to_num(e2.astype(float), nan=0.0)))))
            best = m if best is None else max(best, m)
    return best


def observed(out_dir, summary: dict, g: Guarantees) -> dict:
    """A run's figures beside the theorem's bounds (from summary and trajectories)."""
    out = {
        "max_abs_accel": summary.get("max_abs_accel"), "control_bound": g.control_bound,
        # min over the run of x_{i-1} - x_i - offset (min_gap is bumper to bumper)
        "min_spacing": (summary["min_gap"] + g.contact_floor) if summary.get("min_gap") is not None else None,
        "spacing_floor": g.spacing_floor, "collisions": summary.get("collisions"),
    }
    max_delta = max_logged_delta(Path(out_dir))
    if max_delta is not None:
        out["max_delta"] = max_delta
        out["max_delta0"] = g.max_delta0
        out["delta_grew"] = bool(max_delta > g.max_delta0 * (1 + 1e-9) + 1e-9)
    return out


def steady_state(v_d, time_headway: float, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Flow q [veh/s] and density k [veh/m] on Gamma* where the desired speed is ``v_d`` [m/s].

    Front-to-front spacing on Gamma* is offset + T*v: the paper's policy
    (offset 0) gives q = 1/T everywhere; the standstill policy (offset =
    length + s0) gives q = v/(offset + T*v), lower where v is lower.  q = k*v.
    """
    v = np.asarray(v_d, dtype=float)
    spacing = offset + time_headway * v
    return v / spacing, 1.0 / spacing

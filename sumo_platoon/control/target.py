"""The target curve Gamma* and the platoon's initial state (pure numpy).

Gamma* is the set of platoon states with every error zero: each y_i = v_d(x_i)
and x_{i-1} - x_i = offset + T*y_i.  Given the leader's position, the followers
are found one after another by the fixed point x_i = x_{i-1} - offset -
T*v_d(x_i), a contraction because T*M < 1 (M the Lipschitz constant of v_d).
"""
from __future__ import annotations

import numpy as np

#: The fixed-point iteration stops when an iterate moves less than this [m] ...
FIXED_POINT_TOL = 1e-12
#: ... or after this many iterations (T*M < 1 converges long before).
FIXED_POINT_ITERATIONS = 200


class PlacementError(ValueError):
    """An initial platoon that does not fit on the route."""


def target_curve(profile, x1, n: int, time_headway: float, offset: float = 0.0,
                 tol: float = FIXED_POINT_TOL):
    """Points of Gamma* with the leader at ``x1``: positions [m] and speeds [m/s], one row per ``x1``.

    Parameters
    ----------
    profile : callable
        v_d(x) [m/s] on arrays of route positions [m].
    x1 : float or array_like
        Leader positions [m]; the result has one row per value.
    n : int
        Vehicles in the platoon.
    time_headway : float
        T [s].
    offset : float
        Added to every front-to-front spacing [m]: 0 for the paper's policy,
        vehicle length + s0 for the standstill policy.
    """
    x1 = np.atleast_1d(np.asarray(x1, dtype=float))
    T = float(time_headway)
    x = np.empty((x1.size, n))
    if n == 0:
        return x, x.copy()
    x[:, 0] = x1
    for i in range(1, n):
        ahead = x[:, i - 1]
        xi = ahead - offset - T * profile(ahead)
        for _ in range(FIXED_POINT_ITERATIONS):
            new = ahead - offset - T * profile(xi)
            done = np.max(np.abs(new - xi)) < tol
            xi = new
            if done:
                break
        x[:, i] = xi
    return x, profile(x)


def initial_state(profile, vehicles: int, time_headway: float, leader_position: float,
                  speed: float | None = None, perturbations=(), spacing_offset: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Initial positions [m] and speeds [m/s], leader first.

    Without ``speed`` the platoon starts on the target curve Gamma*
    (:func:`target_curve`).  With ``speed`` all vehicles drive at that speed,
    ``spacing_offset + T*speed`` apart.  Then each perturbation (an object or
    mapping with ``vehicle`` (1-based), ``dx`` [m] and ``dv`` [m/s]) is added.
    """
    T = float(time_headway)
    if speed is None:
        xs, ys = target_curve(profile, leader_position, vehicles, T, spacing_offset)
        x, y = xs[0], np.asarray(ys[0], dtype=float)
    else:
        steps = np.full(vehicles, spacing_offset + T * speed)
        steps[0] = leader_position
        x = np.subtract.accumulate(steps)   # each one spacing behind the one before
        y = np.full(vehicles, float(speed))
    return perturb(x, y, perturbations)


def perturb(x, y, perturbations) -> tuple[np.ndarray, np.ndarray]:
    """Copies of x [m] and y [m/s] with each perturbation's ``dx``, ``dv`` added to its ``vehicle`` (1-based)."""
    x, y = np.array(x, dtype=float), np.array(y, dtype=float)
    for p in perturbations:
        get = p.get if isinstance(p, dict) else (lambda k, d=0.0, p=p: getattr(p, k, d))
        x[get("vehicle") - 1] += get("dx", 0.0)
        y[get("vehicle") - 1] += get("dv", 0.0)
    return x, y


def check_fits(x: np.ndarray, y: np.ndarray, vehicle_length: float, route_length: float) -> None:
    """Refuse an initial platoon that leaves the route [0, route_length] or overlaps itself."""
    problems = []
    if x.min() - vehicle_length < 0:
        need = -(x.min() - vehicle_length)
        problems.append(f"the last vehicle's rear is {need:.1f} m before the start of the route "
                        f"(its front at x = {x.min():.1f} m, length {vehicle_length:g} m): "
                        f"move [platoon].leader_position forward by at least {need:.1f} m")
    if x.max() > route_length:
        problems.append(f"the leader at x = {x.max():.1f} m is beyond the route's end at {route_length:.1f} m")
    if np.any(y < 0):
        problems.append("initial speeds must be >= 0 m/s (a perturbation dv makes one negative)")
    order = np.argsort(-x, kind="stable")
    if np.any(order != np.arange(x.size)):
        problems.append("perturbations reorder the platoon: every vehicle must start behind the one before it")
    elif x.size > 1 and np.any(x[:-1] - x[1:] < vehicle_length):
        i = int(np.argmax(x[:-1] - x[1:] < vehicle_length)) + 2
        problems.append(f"vehicle {i} starts overlapping vehicle {i - 1} (front-to-front "
                        f"{x[i - 2] - x[i - 1]:.2f} m < vehicle length {vehicle_length:g} m)")
    if problems:
        raise PlacementError("; ".join(problems))

"""The platoon's initial state and its placement on the route (pure numpy)."""
from __future__ import annotations

import numpy as np

from .network import RouteGeometry
from .profile import SpeedProfile


class PlacementError(ValueError):
    """An initial platoon that does not fit on the route."""


def initial_state(profile: SpeedProfile, vehicles: int, time_headway: float, leader_position: float,
                  speed: float | None = None, perturbations=(), spacing_offset: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Initial positions [m] and speeds [m/s], leader first.

    Without ``speed`` the platoon starts on the target curve Gamma*: each
    y_i = v_d(x_i) and x_{i-1} - x_i = T*y_i, solved vehicle by vehicle by
    fixed-point iteration (a contraction, since T*M < 1).  With ``speed`` all
    vehicles drive at that speed, ``T*speed`` apart.  Then each perturbation
    ``{vehicle, dx, dv}`` (1-based index) is added.  ``spacing_offset`` [m] is
    added to every spacing (vehicle length + s0 for the standstill policy).
    """
    T = float(time_headway)
    x = np.empty(vehicles)
    y = np.empty(vehicles)
    x[0] = leader_position
    y[0] = profile(x[0]) if speed is None else speed
    for i in range(1, vehicles):
        if speed is None:
            xi = x[i - 1] - spacing_offset - T * y[i - 1]
            for _ in range(100):
                new = x[i - 1] - spacing_offset - T * profile(xi)
                if abs(new - xi) < 1e-12:
                    break
                xi = new
            x[i], y[i] = xi, profile(xi)
        else:
            x[i], y[i] = x[i - 1] - spacing_offset - T * speed, speed
    for p in perturbations:
        x[p["vehicle"] - 1] += p.get("dx", 0.0)
        y[p["vehicle"] - 1] += p.get("dv", 0.0)
    return x, y


def check_fits(x: np.ndarray, y: np.ndarray, vehicle_length: float, geometry: RouteGeometry) -> None:
    """Refuse an initial platoon that leaves the route or overlaps itself."""
    problems = []
    if x.min() - vehicle_length < 0:
        need = -(x.min() - vehicle_length)
        problems.append(f"the last vehicle's rear is {need:.1f} m before the start of the route "
                        f"(its front at x = {x.min():.1f} m, length {vehicle_length:g} m): "
                        f"move [platoon].leader_position forward by at least {need:.1f} m")
    if x.max() > geometry.length:
        problems.append(f"the leader at x = {x.max():.1f} m is beyond the route's end at {geometry.length:.1f} m")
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

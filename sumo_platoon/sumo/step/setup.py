"""A platoon of the fleet built from its scenario tables: its policy, its road and its driver.

Both ``sumo-platoon run`` (from a prepared scenario) and :func:`~sumo_platoon.sumo.plugin.attach_platoon`
(from a running simulation) build their platoons here, so both step the same fleet.
"""
from __future__ import annotations

from ...control.options import ControlOptions
from ...scenario.schema import PlatoonTable, ProfileTable
from .closures import ClosureWatcher
from .drivers import Policy, driver_for, safety_decel_for
from .fleet import Platoon
from ..route.lane_moves import plan_moves
from .limits import LimitWatcher
from .road import Road


def make_road(geometry, profile, platoon: PlatoonTable, profile_table: ProfileTable, watch_limits: bool = True,
              network=None) -> Road:
    """The road a ``[platoon]`` and a ``[profile]`` table ask for: the limit watcher, the planned lane moves and
    (for a platoon that may change lanes, given its ``network``) the watcher of SUMO's own lane closures."""
    T = platoon.time_headway
    limits = LimitWatcher(geometry, profile_table.ramp_length, T) if watch_limits else None
    closures = None
    if platoon.change_lanes and network is not None:
        closures = ClosureWatcher(network, geometry.edges, geometry.lane_index[0], platoon.move_before,
                                  platoon.move_decel, profile_table.ramp_length, T)
    return Road(geometry, profile, T, limits=limits, limit_change_time=profile_table.limit_change_time,
                lane_moves=plan_moves(geometry, platoon.move_before, platoon.move_decel), closures=closures)


def law_policy(platoon: PlatoonTable, options: ControlOptions) -> Policy:
    """The paper's law (or its family, or a user's law: ``options``) for a ``[platoon]`` table."""
    return Policy(platoon.time_headway, options, platoon.leader, platoon.sensor_range,
                  safety_decel_for(platoon.safety_decel, platoon.leader))


def model_policy(platoon: PlatoonTable, parameters: dict | None = None, cruise_parameter: str | None = None) -> Policy:
    """One of SUMO's models for a ``[platoon]`` table (``parameters``, ``cruise_parameter``: the model's own)."""
    return Policy(platoon.time_headway, None, platoon.leader, platoon.sensor_range, 0.0, parameters,
                  cruise_parameter)


def make_platoon(ids, depart_x, lengths, road: Road, policy: Policy, step_length: float, *, id: str = "platoon",
                 on_lost=None) -> Platoon:
    """A platoon of members ``ids`` (leader first) on ``road``, driven as ``policy`` says."""
    driver = driver_for(policy, list(ids), lengths, step_length)
    return Platoon(id, ids, depart_x, lengths, road, driver, on_lost=on_lost)

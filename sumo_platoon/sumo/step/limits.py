"""Speed limits that change during a run: variable speed signs and ``lane.setMaxSpeed``.

v_d(x) is built from the limits of the platoon's lanes.  When SUMO changes
one of them (a VSS step from the scenario's additional files, or anybody's
``lane.setMaxSpeed``), :class:`LimitWatcher` sees it on its next poll and
rebuilds v_d with the same ramp rule, so the new profile is Lipschitz with
M = (largest limit change) / ramp_length again.  v_d becomes piecewise
constant in time: each change starts the theorem afresh from the state the
platoon is in at that moment.  The controller moves from the old profile to
the new one at once or through a
:class:`~sumo_platoon.control.profile.BlendedProfile`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...control.profile import ProfileError, SpeedProfile
from ..route.network import RouteGeometry


@dataclass
class LimitChange:
    time: float          # [s]
    lane: str
    old: float           # [m/s]
    new: float           # [m/s]
    lipschitz: float     # M of the rebuilt profile [1/s]


class LimitWatcher:
    """Rebuilds v_d when a lane limit along the platoon's route changes.

    Parameters
    ----------
    geometry : RouteGeometry
        The platoon's lanes (``lane_ids``) and where they lie on the route.
    ramp_length : float
        [m], as for the initial profile.
    time_headway : float
        T [s]: a rebuilt profile must keep M < 1/T.
    limits : array_like, optional
        The limits the current profile was built from (default: the network's).
    """

    def __init__(self, geometry: RouteGeometry, ramp_length: float, time_headway: float, limits=None):
        self.geometry = geometry
        self.ramp_length = float(ramp_length)
        self.time_headway = float(time_headway)
        self.limits = np.array(geometry.speed_limit if limits is None else limits, dtype=float)
        self._limits_list = self.limits.tolist()
        self.changes: list[LimitChange] = []
        self.rebuilt: list[tuple[float, SpeedProfile]] = []   # (time [s], the profile built then)

    def profile_for(self, limits) -> SpeedProfile:
        g = self.geometry
        profile = SpeedProfile.from_limits(g.start, g.end, limits, self.ramp_length)
        profile.check_theorem(self.time_headway)
        return profile

    def update(self, time: float, limits) -> SpeedProfile | None:
        """The new profile if ``limits`` differ from the last ones, else None.

        Raises :class:`ProfileError` if the new limits break M < 1/T.  A list
        (the usual per-step poll) that equals the last limits costs one comparison.
        """
        if isinstance(limits, list) and limits == self._limits_list:
            return None
        limits = np.asarray(limits, dtype=float)
        changed = np.flatnonzero(limits != self.limits)
        if changed.size == 0:
            return None
        try:
            profile = self.profile_for(limits)
        except ProfileError as exc:
            lanes = ", ".join(self.geometry.lane_ids[k] for k in changed)
            raise ProfileError(f"at t = {time:.2f} s the limit of lane(s) {lanes} changed: {exc}") from None
        for k in changed:
            self.changes.append(LimitChange(time, self.geometry.lane_ids[k], float(self.limits[k]),
                                            float(limits[k]), profile.lipschitz))
        self.limits = limits.copy()
        self._limits_list = self.limits.tolist()
        self.rebuilt.append((float(time), profile))
        return profile

    def follow(self, time: float, geometry: RouteGeometry, limits, profile: SpeedProfile) -> None:
        """From now on watch the lanes of ``geometry`` (a lane closure moved the platoon), whose v_d is ``profile``."""
        self.geometry = geometry
        self.limits = np.array(limits, dtype=float)
        self._limits_list = self.limits.tolist()
        if self.rebuilt and self.rebuilt[-1][0] == float(time):   # one v_d per instant (a limit changed too)
            self.rebuilt[-1] = (float(time), profile)
        else:
            self.rebuilt.append((float(time), profile))

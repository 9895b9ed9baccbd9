"""SUMO's safe speed for automated vehicles that other drivers see as their vType's human driver.

SUMO keeps one reaction time tau per vehicle, and uses it twice:

* a lane changer needs the secure gap of its new follower's car-following model, about the follower's
  speed times the follower's tau (``MSLaneChanger::checkChange`` asks ``getSecureGap`` of the follower's model);
* the vehicle's own safe speed behind the vehicle ahead (``MSCFModel::maximumSafeFollowSpeed``: react after
  tau, then brake) bounds any speed set by TraCI while bit 0 of its speed mode is set.

An automated vehicle keeps its vType's tau, so lane changers leave it the gap they leave a human driver of
that vType.  Its own safe speed with that tau would then hold the law back behind the vehicle ahead (a member
at T = 1 s behind a tau of 1.3 s, say).  So in a step in which SUMO's safe speed would lower the law's command
for the vehicle ahead, :class:`SumoSafeSpeed` turns bit 0 off for that vehicle: the law's safety cap, the
same bound with one step of reaction, guards it then.  SUMO itself says what its safe speed behind the leader
is (``vehicle.getFollowSpeed``: its own model, tau and update method).  In every other step SUMO's safe speed
stays on, with what it does besides the vehicle ahead: a stop, a junction's foes, a red light, the end of a
lane the vehicle must leave.  A mode is set only when it changes.
"""
from __future__ import annotations

from operator import itemgetter

import numpy as np

#: Bit 0 of SUMO's speed mode: SUMO's safe speed bounds the speed TraCI sets.
SAFE_SPEED_BIT = 1
#: [m/s] rounding allowed when comparing speeds
EPS = 1e-6
#: What the automated vehicles keep of the vehicles seen ahead (here their braking, read again when one comes back
#: ahead; the estimate's numbers of them) is forgotten, but for those ahead now, once it holds more than twice the
#: vehicles driven plus this many (a long run sees every car of its demand ahead once).
FORGET_BEYOND = 256


class SumoSafeSpeed:
    """Bit 0 of each automated vehicle's speed mode, on unless SUMO's safe speed would brake it for the vehicle
    ahead (see the module doc).  ``speed_mode`` is the vehicles' mode with bit 0 set; ``dt`` the step [s]."""

    def __init__(self, kernel, speed_mode: int, dt: float):
        self.kernel = kernel
        self.dt = float(dt)
        self.modes = (int(speed_mode), int(speed_mode) & ~SAFE_SPEED_BIT)   # (on, off)
        self.decel_of: dict[str, float] = {}     # a vehicle seen ahead -> its apparentDecel [m/s^2]
        self.off_steps = 0                       # vehicle-steps with bit 0 off

    def limits(self, vid: str) -> tuple[float, float]:
        """A vehicle's vType's accel [m/s^2] and maxSpeed [m/s]: what bounds its model's next speed (:meth:`apply`
        takes them for every vehicle)."""
        return self.kernel.acceleration_limits(vid)

    def apply(self, ids, speed, command, gap, leaders, speed_ahead, accel, max_speed, off) -> None:
        """Bit 0 off for the vehicles whose ``command`` [m/s] SUMO's safe speed would lower behind their
        ``leaders``; on for the others.  ``speed`` [m/s] now; ``gap`` [m] from the front plus the minGap to the
        leader (SUMO's own measure), NaN where there is none; ``speed_ahead`` [m/s] the leader's; ``accel``
        [m/s^2] and ``max_speed`` [m/s] each vehicle's :meth:`limits`; ``off`` whether each vehicle's bit 0 is off
        now (a bool array, updated here)."""
        n = len(ids)
        ahead = np.flatnonzero(~np.isnan(gap))
        now = np.zeros(n, dtype=bool)
        if ahead.size:
            who, lead = _pick(ids, ahead), _pick(leaders, ahead)
            decel = list(map(self.decel_of.get, lead))
            if None in decel:
                unknown = list(dict.fromkeys(v for v, d in zip(lead, decel) if d is None))
                self.decel_of.update(zip(unknown, self.kernel.apparent_decels(unknown).tolist()))
                decel = list(map(self.decel_of.__getitem__, lead))
            if len(self.decel_of) > 2 * n + FORGET_BEYOND:
                self.decel_of = dict(zip(lead, decel))
            v = speed[ahead]
            safe = self.kernel.follow_speeds(who, v, gap[ahead], speed_ahead[ahead], decel, lead)
            # SUMO's model gives at most its next speed under its own accel and maxSpeed: below that, the
            # leader binds it; at that bound, a command above it is one SUMO's safe speed may lower
            bound = np.minimum(v + self.dt * accel[ahead], max_speed[ahead])
            binds = safe < bound - EPS
            c = command[ahead]
            now[ahead] = np.where(binds, c > safe - EPS, c > bound + EPS)
        self.off_steps += int(np.count_nonzero(now))
        for j in np.flatnonzero(now != off).tolist():
            self.kernel.set_speed_mode(ids[j], self.modes[int(now[j])])
        off[:] = now


def _pick(items, rows) -> list:
    """``items`` at ``rows`` (an array of indices, ascending) as a list."""
    if rows.size == len(items):   # every one: rows is 0 .. n-1
        return list(items)
    if rows.size == 1:
        return [items[int(rows[0])]]
    return list(itemgetter(*rows.tolist())(items))

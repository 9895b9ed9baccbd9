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
same bound with one step of reaction, guards it then.  In every other step SUMO's safe speed stays on, with
what it does besides the vehicle ahead: a stop, a junction's foes, a red light, the end of a lane the vehicle
must leave.  A mode is set only when it changes.
"""
from __future__ import annotations

import numpy as np

from ...control.safety import krauss_safe_speed

#: Bit 0 of SUMO's speed mode: SUMO's safe speed bounds the speed TraCI sets.
SAFE_SPEED_BIT = 1
#: [m/s] SUMO's safe speed behind a vehicle (its own discretisation, its emergency braking) lies at most this
#: far below :func:`~sumo_platoon.control.safety.krauss_safe_speed` at the same tau, decel and gap (about
#: 0.16 m/s over 3000 random states with SUMO 1.28, as tests/test_lane_change_gap.py measures it): a command
#: above the formula's speed less this margin counts as one that SUMO would lower.
MARGIN = 0.25


class SumoSafeSpeed:
    """Bit 0 of each automated vehicle's speed mode, on unless SUMO's safe speed would brake it for the vehicle
    ahead (see the module doc).  ``speed_mode`` is the vehicles' mode with bit 0 set."""

    def __init__(self, kernel, speed_mode: int):
        self.kernel = kernel
        self.modes = (int(speed_mode), int(speed_mode) & ~SAFE_SPEED_BIT)   # (on, off)
        self.tau: dict[str, float] = {}                  # automated vehicle -> its SUMO tau [s]
        self.decel: dict[str, float] = {}                # automated vehicle -> its decel [m/s^2]
        self.ahead: dict[str, float] = {"": np.nan}      # any vehicle seen ahead -> its apparentDecel [m/s^2]
        self.off: set[str] = set()                       # vehicles whose bit 0 is off now
        self.off_steps = 0                               # vehicle-steps with bit 0 off

    def enter(self, vid: str) -> None:
        """A vehicle taken over (its speed mode is the one with bit 0 set)."""
        self.tau[vid], self.decel[vid] = self.kernel.following_parameters(vid)

    def leave(self, vid: str) -> None:
        self.tau.pop(vid, None)
        self.decel.pop(vid, None)
        self.off.discard(vid)

    def apply(self, ids, command, gap, min_gap: float, leaders, speed_ahead) -> None:
        """Bit 0 off for the vehicles whose ``command`` [m/s] SUMO's safe speed would lower behind their
        ``leaders`` (``gap``: bumper gap [m], NaN: none; ``speed_ahead`` [m/s]); on for the others."""
        n = len(ids)
        tau = np.fromiter(map(self.tau.__getitem__, ids), float, n)
        decel = np.fromiter(map(self.decel.__getitem__, ids), float, n)
        unknown = [v for v in dict.fromkeys(leaders) if v not in self.ahead]
        if unknown:
            self.ahead.update(zip(unknown, self.kernel.apparent_decels(unknown).tolist()))
        decel_ahead = np.fromiter(map(self.ahead.__getitem__, leaders), float, n)
        # SUMO's leader's braking: the larger of the two (MSCFModel::maximumSafeFollowSpeed)
        sumo = krauss_safe_speed(gap - min_gap, speed_ahead, decel, np.fmax(decel, decel_ahead), tau)
        with np.errstate(invalid="ignore"):
            off = command > sumo - MARGIN   # NaN (nothing ahead): on
        self.off_steps += int(off.sum())
        was = np.fromiter(map(self.off.__contains__, ids), bool, n)
        for j in np.flatnonzero(off != was).tolist():
            vid = ids[j]
            self.kernel.set_speed_mode(vid, self.modes[int(off[j])])
            if off[j]:
                self.off.add(vid)
            else:
                self.off.discard(vid)

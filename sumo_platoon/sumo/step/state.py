"""What one step of the fleet produced: :class:`StepState`, and a platoon's record of the run.

A step's state covers every controlled vehicle still driving: the scenario's platoons, platoon after
platoon, each leader first, then the vehicles taken over from traffic.  :meth:`StepState.part` is one
platoon's rows; ``platoon`` says which platoon each vehicle of the traffic is in.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...control.law import Feedback


def headway_and_gap(spacing, y, length_ahead):
    """Time headway spacing/v [s] and bumper gap spacing - length ahead [m]; NaN where the spacing is
    (nobody ahead), inf where a vehicle stands."""
    if y.size and y.min() > 0:   # the usual step: a NaN spacing (nobody ahead) stays NaN
        headway = spacing / y
    else:
        headway = np.divide(spacing, y, out=np.full(y.shape, np.inf), where=y > 0)
        headway[np.isnan(spacing)] = np.nan
    return headway, spacing - length_ahead


@dataclass
class StepState:
    """One step of the controlled vehicles (only vehicles still driving): the scenario's platoons, platoon after
    platoon, leader first (the rows ``bounds`` divides), then the vehicles taken over from traffic."""

    time: float             # [s]
    ids: np.ndarray         # SUMO vehicle ids
    index: np.ndarray       # 1-based position in the vehicle's platoon (as the platoon was formed)
    x: np.ndarray           # route position of the front bumper [m]
    speed: np.ndarray       # [m/s] as SUMO reports it
    v_desired: np.ndarray   # v_d(x) [m/s]
    feedback: Feedback      # command, branch, errors
    command_speed: np.ndarray  # speed sent to SUMO for the next step [m/s] (NaN: nothing commanded)
    headway: np.ndarray     # (x_ahead - x) / v [s], NaN for a vehicle with nothing ahead
    gap: np.ndarray         # bumper-to-bumper gap [m], NaN for a vehicle with nothing ahead
    estimate: np.ndarray | None = None   # with delay compensation: what the predecessor's prediction rests on
                                         # (control.delay.SOURCE_NAMES: none, radar, v2v)
    capped: np.ndarray | None = None     # True where a speed cap (safety, lane move) lowered the command
    #: 1-based number of each vehicle among every vehicle of the fleet (where its statistics and log rows go);
    #: None: ``index``
    number: np.ndarray | None = None
    #: row offsets of the platoons: platoon k of :attr:`platoons` is rows ``bounds[k]:bounds[k + 1]``
    bounds: np.ndarray | None = None
    platoons: tuple = ()
    #: the kernel's lane code of each vehicle where the step read it (automated vehicles in traffic), else None
    lane_codes: np.ndarray | None = None
    #: the id of each vehicle's platoon where platoons form and split in traffic, else None
    platoon: np.ndarray | None = None
    #: speed [m/s] of the vehicle ahead of each vehicle, the one at ``ahead_gap`` (NaN: nothing), for the safety
    #: measures; None: not known
    ahead_speed: np.ndarray | None = None
    #: bumper gap [m] to whatever is ahead of each vehicle, a head's SUMO leader included where the step read it
    #: (NaN: nothing seen); None: ``gap``
    ahead_gap: np.ndarray | None = None

    @property
    def fixed(self) -> int:
        """Rows of the scenario's platoons (the first rows); the rest are the vehicles taken over from traffic."""
        return int(self.bounds[-1]) if self.bounds is not None else self.ids.size

    @property
    def position(self) -> np.ndarray:
        """``number``, or ``index`` where there is none: where a vehicle's statistics and log rows go."""
        return self.index if self.number is None else self.number

    def part(self, k: int) -> "StepState":
        """The rows of the k-th platoon of this step, as a state of their own (numbered by ``index``)."""
        if self.bounds is None:
            return self
        rows = slice(int(self.bounds[k]), int(self.bounds[k + 1]))
        fb = self.feedback

        def cut(a):
            return None if a is None else a[rows]

        return StepState(self.time, self.ids[rows], self.index[rows], self.x[rows], self.speed[rows],
                         self.v_desired[rows], type(fb)(*(a[rows] for a in fb)), self.command_speed[rows],
                         self.headway[rows], self.gap[rows], cut(self.estimate), cut(self.capped),
                         platoons=(self.platoons[k],), ahead_speed=cut(self.ahead_speed), ahead_gap=cut(self.ahead_gap))


#: The name the plugin's users know a step's state by.
PlatoonState = StepState


@dataclass
class PlatoonOutcome:
    """What a platoon did besides driving, for the run's summary."""

    limit_changes: list = field(default_factory=list)     # LimitChange records
    profiles_rebuilt: list = field(default_factory=list)  # (time [s], SpeedProfile) of each rebuilt v_d
    lane_moves: list = field(default_factory=list)        # LaneMove records
    capped_steps: int = 0                                 # member-steps the safety cap lowered a command
    lost: list = field(default_factory=list)              # (time [s], vehicle id) of members lost
    closures: list = field(default_factory=list)          # LaneClosure records: SUMO closed or opened a lane
    law_clipped: int = 0                                  # member-steps a user's law was bounded (LawGuard)

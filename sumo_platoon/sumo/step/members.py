"""The members stage of a fleet's step: who arrived, who vanished, who comes from traffic and who goes.

A platoon's member that SUMO lists as arrived leaves; one that vanished before its route's end is lost (the
member behind then follows the next member ahead).  The automated vehicles come and go with their teleports and
departures (:meth:`~.traffic.Traffic.comes_and_goes`).
"""
from __future__ import annotations

from ...analysis.table import isin


class Members:
    """The members stage of ``fleet`` (a :class:`~.fleet.Fleet`)."""

    def __init__(self, fleet):
        self.fleet = fleet

    def enter_and_leave(self, time: float) -> None:
        """Arrivals leave; the automated vehicles' teleports and departures come and go."""
        fleet = self.fleet
        arrived = fleet.kernel.arrived_ids_at(time)
        if fleet.traffic is not None:
            fleet.traffic.comes_and_goes(time, arrived)
        if arrived and fleet.rows.fixed:
            self.leave(time, arrived)

    def leave(self, time: float, gone) -> None:
        """Members no longer in SUMO leave: arrived if they were at their route's end at the last step, else lost.

        SUMO lists a vehicle removed from outside (``vehicle.remove``) among the arrived ones; a real
        arrival had its front within two steps (plus 1 m) of the route's end at the last step.
        """
        fleet = self.fleet
        gone = list(gone)
        if not fleet.rows.fixed:
            return
        hit = isin(fleet.rows["ids"][:fleet.rows.fixed], gone)
        if not hit.any():
            return
        mine = fleet.rows["ids"][:fleet.rows.fixed][hit].tolist()   # before a lost member's row goes
        for p in [q for q in fleet.platoons if q.stop > q.start and hit[q.block].any()]:
            was = fleet.state_of(p)
            if was is not None:
                early = isin(was.ids, gone) & (was.x + was.speed * fleet.step_length * 2 + 1.0 < p.road.length)
                lost = [str(v) for v in was.ids[early]]
                if lost:
                    p.lose(lost, time)
        fleet.drop(mine)

    def vanished(self, time: float, gone: list) -> None:
        """Vehicles SUMO no longer knows when they are read (a script that stepped SUMO more than once since the last
        step): a platoon's members arrived or were lost, by the rule of :meth:`leave` (never seen driving: lost);
        automated vehicles leave."""
        fleet = self.fleet
        if fleet.traffic is not None:
            fleet.traffic.leave(time, gone, "vanished")
        mine = set(gone) & set(fleet.rows.ids[:fleet.rows.fixed])
        if not mine:
            return
        if fleet.last_state is None:   # never seen driving: nothing says it arrived
            for p in fleet.platoons:
                lost = [str(v) for v in p.members if v in mine]
                if lost:
                    p.lose(lost, time)
        else:
            self.leave(time, mine)
        fleet.form()

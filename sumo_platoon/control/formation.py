"""Platoons that form and split in traffic: who follows whom, as a pure function of one step's arrays.

Each automated vehicle (a *row*) may be *linked* to the automated vehicle it follows: the link makes it a
platoon member that keeps the time headway T behind that vehicle.  A vehicle with no link is a platoon's
*head*: it drives v_d(x) and keeps a larger time headway to whatever is ahead.  The links of a step form
chains; a chain is a platoon, its head first.

:func:`update_links` takes the links of the last step and what SUMO reports now, and returns the links of
this step with the events that changed them:

- a link **holds** while the linked vehicle is still the one SUMO reports ahead, the gap is at most the
  split distance and the two routes share the next stretch of road;
- it **splits** otherwise, with the reason: ``cut-in`` (a vehicle not automated came in between),
  ``lane change`` (another automated vehicle, or none, is ahead now: one of them changed lanes),
  ``gap`` (the gap opened beyond the split distance), ``routes`` (the routes part);
- a head **joins** the automated vehicle ahead when it is within the join distance, their routes go on
  together, that vehicle has no other follower linked, and the platoon it would join, with the head's own
  platoon, has at most ``max_size`` vehicles; else it stays a head, and the step records the join the
  cap refused (event ``refused``, reason ``size cap``).

No SUMO here: the caller reads the leaders and gaps, and decides whether routes part.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Event names of :class:`LinkEvents` and of ``platoons.csv``.
JOIN, SPLIT, REFUSED = "join", "split", "refused"
#: Reasons of a split, and of a refused join.
CUT_IN, LANE_CHANGE, GAP, ROUTES, SIZE_CAP = "cut-in", "lane change", "gap", "routes", "size cap"


class LinkEvents(NamedTuple):
    """What changed in one step: parallel lists, one entry per event."""

    rows: list       # the row whose link changed
    events: list     # JOIN, SPLIT or REFUSED
    reasons: list    # why (a split's reason; JOIN's is "closed up")
    others: list     # the row it joined, or was linked to (-1: none)


def chains(link: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The head of each row's platoon and the row's place in it (1 = the head), by pointer jumping.

    ``link[i]`` is the row that row i follows in its platoon, -1 for a head.  Links must form chains
    (no row linked to by two rows, no cycle).
    """
    n = link.size
    rows = np.arange(n)
    root = link < 0
    p = np.where(root, rows, link)
    d = (~root).astype(np.int64)
    while True:
        q = p[p]
        if (q == p).all():
            break
        d = d + d[p]   # a head has d = 0: adding it changes nothing
        p = q
    return p, d + 1


def update_links(link, leader_row, has_leader, gap, parts, *, join_distance: float, split_distance: float,
                 max_size: int, chains_of=chains) -> tuple[np.ndarray, LinkEvents]:
    """This step's links from the last step's and what SUMO reports now (see the module's docstring).

    Parameters
    ----------
    link : ndarray of int
        The last step's links (-1: a head), for this step's rows.
    leader_row : ndarray of int
        The row of the vehicle SUMO reports ahead of each row, when it is an automated one; -1 otherwise.
    has_leader : ndarray of bool
        Whether SUMO reports any vehicle ahead within the sensor range.
    gap : ndarray of float
        The bumper gap [m] to that vehicle (NaN: none).
    parts : ndarray of bool
        Whether the row's route and its leader's part within the next stretch of road.
    join_distance, split_distance : float
        [m] the largest gap at which a head joins the vehicle ahead, and beyond which a link splits.
    max_size : int
        The most vehicles a platoon may have.
    chains_of : callable
        :func:`chains`, or a function that gives the same answer (one that remembers its last, say).

    Returns
    -------
    ndarray, LinkEvents
        The links of this step, and what changed.
    """
    link = np.asarray(link, dtype=np.int64)
    ev = LinkEvents([], [], [], [])
    with np.errstate(invalid="ignore"):
        near_split = gap <= split_distance
        near_join = gap <= join_distance
    linked = link >= 0
    keep = linked & (leader_row == link) & near_split & ~parts
    broken = np.flatnonzero(linked & ~keep)
    for i in broken.tolist():
        if leader_row[i] != link[i]:
            reason = CUT_IN if (has_leader[i] and leader_row[i] < 0) else LANE_CHANGE
        elif not near_split[i]:
            reason = GAP
        else:
            reason = ROUTES
        ev.rows.append(i), ev.events.append(SPLIT), ev.reasons.append(reason), ev.others.append(int(link[i]))
    new = np.where(keep, link, -1)
    # heads that may join the automated vehicle ahead; one follower per vehicle
    want = np.flatnonzero((new < 0) & (leader_row >= 0) & near_join & ~parts)
    if want.size:
        new = _joins(new, want, leader_row, max_size, ev, chains_of)
    return new, ev


def _joins(new, want, leader_row, max_size: int, ev: LinkEvents, chains_of=chains):
    """Link the heads ``want`` to the vehicle ahead of each, in row order, within the size cap."""
    taken = np.zeros(new.size, dtype=bool)
    taken[new[new >= 0]] = True
    head_array, _ = chains_of(new)
    head_array = head_array.copy()   # changed below at each join
    size = np.bincount(head_array, minlength=new.size).tolist()
    # Python lists in the loop: one element at a time, they are read faster than numpy arrays
    taken, head, leader_row = taken.tolist(), head_array.tolist(), leader_row[want].tolist()
    for i, ahead in zip(want.tolist(), leader_row):
        if taken[ahead] or ahead == i or head[ahead] == head[i]:
            continue
        if size[head[ahead]] + size[head[i]] > max_size:
            ev.rows.append(i), ev.events.append(REFUSED), ev.reasons.append(SIZE_CAP), ev.others.append(ahead)
            continue
        new[i] = ahead
        taken[ahead] = True
        size[head[ahead]] += size[head[i]]
        head_array[head_array == head[i]] = head[ahead]
        head = head_array.tolist()
        ev.rows.append(i), ev.events.append(JOIN), ev.reasons.append("closed up"), ev.others.append(ahead)
    return new

"""The links stage of the automated vehicles in traffic: platoons that form and split as they drive.

Consecutive automated vehicles form platoons (:func:`~sumo_platoon.control.formation.update_links`): a row's
``link`` is the row it follows as a platoon member (-1: it heads a platoon), its ``platoon`` the id of its
platoon.  :class:`FormingLinks` updates them each step and records every enter, join, split, refused join and
leave (``platoons.csv``) and, every second, the size of every platoon of two or more (``platoon_sizes.csv``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...control.formation import CUT_IN, JOIN, REFUSED, SPLIT, chains, update_links

#: ``platoons.csv``'s events of V2V: a member drives on its radar with the head's headway, and back.
DEGRADE, RECOVER = "degrade", "recover"


@dataclass
class PlatoonEvents:
    """What the platoons did during the run: ``platoons.csv``'s rows, and counts for the summary."""

    rows: list = field(default_factory=list)    # (time [s], platoon, vehicle, event, reason)
    cut_ins: int = 0
    refused: int = 0
    sizes: list = field(default_factory=list)   # (time [s], sizes of the platoons then), every second


class LastChains:
    """:func:`~sumo_platoon.control.formation.chains`, remembering its last links and answer: the links change only
    when a platoon forms or splits or a row comes or goes, so most steps ask for the same links again.  The
    arrays it gives are its own: not to be changed."""

    def __init__(self):
        self.link = np.zeros(0, dtype=np.int64)
        self.answer = chains(self.link)

    def __call__(self, link: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if link.shape != self.link.shape or not (link == self.link).all():
            self.link = link.copy()
            self.answer = chains(self.link)
            for a in self.answer:
                a.flags.writeable = False
        return self.answer


class FormingLinks:
    """Who follows whom among the automated vehicles (``rows``: their :class:`~.rows.Region`), and the record.

    ``policy`` gives ``join_distance``, ``split_distance``, ``max_size`` and ``route_lookahead``; ``profiles``
    says where two routes part.
    """

    def __init__(self, rows, policy, profiles):
        self.rows = rows
        self.policy = policy
        self.profiles = profiles
        self.events = PlatoonEvents()
        self.next_platoon = 0
        self._next_sizes = 0.0
        self._chains = LastChains()

    def new_platoon(self) -> int:
        self.next_platoon += 1
        return self.next_platoon

    def enter(self, time: float, r: int) -> None:
        """Row ``r`` is taken over: a platoon of one."""
        rows = self.rows
        rows.col("link")[r] = -1
        rows.col("refused")[r] = False
        rows.col("platoon")[r] = self.new_platoon()
        self.events.rows.append((time, int(rows.col("platoon")[r]), rows.id(r), "enter", "taken over"))

    def leave(self, time: float, r: int, reason: str) -> None:
        """Row ``r`` leaves (before its row goes): the vehicle behind it heads a platoon of its own if ``r`` was
        a member; if ``r`` was a head, the next one leads the same platoon."""
        rows = self.rows
        platoon = rows.col("platoon")
        self.events.rows.append((time, int(platoon[r]), rows.id(r), "leave", reason))
        link = rows["link"]
        for f in np.flatnonzero(link == r).tolist():   # at most one follower
            link[f] = -1
            if link[r] >= 0:   # out of the middle: the vehicles behind are a platoon of their own
                platoon[f] = self.new_platoon()
                self.events.rows.append((time, int(platoon[f]), rows.id(f), SPLIT, "ahead left"))
                self._relabel(f)

    def _relabel(self, head: int) -> None:
        """Every vehicle behind ``head`` in its chain takes its platoon id."""
        top, _ = self._chains(self.rows["link"])
        self.rows["platoon"][top == head] = self.rows.col("platoon")[head]

    def update(self, time: float, x, lead, gap):
        """This step's links (joins, splits, refused joins), recorded; each row's platoon id follows its head.

        ``lead``: the row of the automated vehicle SUMO reports ahead of each row (-1: none or not ours), ``gap``
        [m] the bumper gap to what is ahead (NaN: nothing within range).  Returns the links, and each row's head
        and place in its platoon (:func:`chains` of the links).
        """
        p, rows, n = self.policy, self.rows, self.rows.n
        parts = np.zeros(n, dtype=bool)
        route = rows["route"]
        other = np.flatnonzero((lead >= 0) & (route != route[np.maximum(lead, 0)]))
        for r in other.tolist():
            parts[r] = self.profiles.parts(int(route[r]), float(x[r]), int(route[lead[r]]), p.route_lookahead)
        with np.errstate(invalid="ignore"):
            has = ~np.isnan(gap)
        link, ev = update_links(rows["link"], lead, has, gap, parts, join_distance=p.join_distance,
                                split_distance=p.split_distance, max_size=p.max_size, chains_of=self._chains)
        platoon = rows.col("platoon")
        refused = np.zeros(n, dtype=bool)
        for r, event, reason, other_row in zip(ev.rows, ev.events, ev.reasons, ev.others):
            vid = rows.id(r)
            if event == SPLIT:
                self.events.rows.append((time, int(platoon[r]), vid, SPLIT, reason))
                platoon[r] = self.new_platoon()
                self.events.cut_ins += reason == CUT_IN
            elif event == JOIN:
                platoon[r] = platoon[other_row]
                self.events.rows.append((time, int(platoon[r]), vid, JOIN, reason))
            elif event == REFUSED:
                refused[r] = True
                if not rows["refused"][r]:   # once, not every step the cap refuses it
                    self.events.rows.append((time, int(platoon[other_row]), vid, REFUSED, reason))
                    self.events.refused += 1
        head, place = self._chains(link)
        if ev.rows:
            platoon[:n] = platoon[head]
        rows["refused"][:] = refused
        rows["link"][:] = link
        return link, head, place

    def note_v2v(self, time: float, rows_changed, degraded) -> None:
        """Members that began (``degraded`` True) or ended driving on their radar for want of V2V messages."""
        platoon = self.rows.col("platoon")
        for r, down in zip(rows_changed.tolist(), degraded.tolist()):
            self.events.rows.append((time, int(platoon[r]), self.rows.id(r), DEGRADE if down else RECOVER,
                                     "v2v lost" if down else "v2v back"))

    def record_sizes(self, time: float, link, head) -> None:
        """Every second: the size of every platoon of two or more (``head``: each row's head)."""
        if time + 1e-9 < self._next_sizes:
            return
        self._next_sizes = time + 1.0
        size = np.bincount(head, minlength=self.rows.n)
        heads = np.flatnonzero((link < 0) & (size >= 2))
        platoon = self.rows.col("platoon")
        self.events.sizes.append((time, [(int(platoon[h]), int(size[h])) for h in heads.tolist()]))

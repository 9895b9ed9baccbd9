"""Several platoons stepped as one: one read, one pass of the law and one write per step for all of them.

A run with a hundred platoons would otherwise pay each platoon's fixed cost
every step (two dozen small array operations, a read and a write call).
:class:`PlatoonBatch` steps the controllers of consecutive platoons that
drive by the paper's law in platoon order together: their members are one
array, v_d is evaluated once per distinct profile, the law is one pass of
:func:`~sumo_platoon.control.law.chain_feedback` with each platoon's leader
marked, and platoons on the same lanes share one poll of the speed limits.

A batch does exactly what stepping each controller does (``tests/test_batch.py``
compares them bit for bit): arrivals, lost members and rebuilt profiles go
through the controllers themselves, and the batch re-forms its arrays after them.
"""
from __future__ import annotations

import numpy as np

from ..control.law import chain_feedback
from .controller import PlatoonController, PlatoonState, _Empty as Empty, headway_and_gap


def can_batch(controller) -> bool:
    """True for a controller a batch can step: the paper's law on the platoon order, an ideal actuator,
    no cap, no lane moves and v_d that never blends in time."""
    return (isinstance(controller, PlatoonController) and controller.chained and controller._ideal_actuator
            and (controller.limits is None or controller.limit_change_time == 0))


class PlatoonBatch:
    """The controllers of consecutive platoons (see :func:`can_batch`), stepped together.

    ``step()`` returns one :class:`PlatoonState` over every member still
    driving, platoon after platoon; its ``number`` counts the batch's vehicles
    (the first platoon's 1..n, then the next one's n+1..), so that one
    :class:`~sumo_platoon.analysis.metrics.RunningStats` and one log append
    serve the whole batch; ``index`` is each one's place in its own platoon.
    """

    def __init__(self, kernel, controllers):
        self.kernel = kernel
        self.controllers = list(controllers)
        sizes = [c.ids.size for c in self.controllers]
        self.first_number = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
        self.ids = np.concatenate([c.ids for c in self.controllers])
        self.step_length = self.controllers[0].step_length
        self.last_state: PlatoonState | None = None
        # platoons on the same lanes read one poll of their limits; the last poll of each group
        groups: dict[tuple, list] = {}
        for c in self.controllers:
            if c.limits is not None:
                groups.setdefault(tuple(c.geometry.lane_ids), []).append(c)
        self._limit_groups = [(list(lanes), members, None) for lanes, members in groups.items()]
        self._form()

    # --- the members as one array ------------------------------------------------------------
    def _form(self) -> None:
        """Concatenate every controller's members (again after arrivals, losses or a rebuilt profile)."""
        live = [(c, n0) for c, n0 in zip(self.controllers, self.first_number) if c._member_list]
        self._live = live
        self._member_list = [i for c, _ in live for i in c._member_list]
        if not live:
            return
        self._members = np.concatenate([c._members for c, _ in live])
        self._index = np.concatenate([c._member_number for c, _ in live])
        self._number = np.concatenate([c._member_number + n0 for c, n0 in live])
        self._depart_x = np.concatenate([c._member_depart_x for c, _ in live])
        self._length_ahead = np.concatenate([c._length_ahead for c, _ in live])
        sizes = [len(c._member_list) for c, _ in live]
        self._bounds = np.concatenate(([0], np.cumsum(sizes)))
        self._leaders = self._bounds[:-1]
        headways = {c.time_headway for c, _ in live}
        self._time_headway = headways.pop() if len(headways) == 1 else \
            np.repeat([c.time_headway for c, _ in live], sizes)
        self._profiles = [c.profile for c, _ in live]
        self._profile_groups = _profile_groups(self._profiles, self._bounds)

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, platoon after platoon."""
        return self._members if self._member_list else np.empty(0, dtype=object)

    # --- one step -----------------------------------------------------------------------------
    def step(self) -> PlatoonState | None:
        """Members, read, limits, compute, apply for every platoon of the batch; None once all are empty."""
        if not self._member_list:
            self.last_state = None
            return None
        time = self.kernel.time()
        if self.kernel.arrived_ids_at(time):
            self.leave(time)
            if not self._member_list:
                self.last_state = None
                return None
        read = self._read()
        if read is None:   # every member left (a script stepped SUMO more than once since the last step)
            self.last_state = None
            return None
        x, y = read
        self._watch_limits(time)
        v_d, dv_d = self._desired_speeds(x)
        fb, spacing = chain_feedback(x, y, v_d, dv_d, self._time_headway, self._leaders)
        headway, gap = headway_and_gap(spacing, y, self._length_ahead)
        command = np.maximum(y + fb.accel * self.step_length, 0.0)
        self.kernel.set_speeds(self._member_list, command)
        self.last_state = PlatoonState(time, self._members, self._index, x, y, v_d, fb, command, headway, gap,
                                       number=self._number)
        return self.last_state

    def _read(self):
        """Route positions [m] and speeds [m/s] of every member (None: none is left); a controller finds its
        vanished members first, arrived or lost."""
        while self._member_list:
            try:
                dist, y = self.kernel.read_motion(self._member_list)
                return self._depart_x + dist, y
            except self.kernel.errors:
                self._hand_states()
                for c, _ in self._live:
                    try:
                        c.read()   # settles its own vanished members (or raises what is not one of them)
                    except Empty:
                        pass
                self._form()
        return None

    def _watch_limits(self, time: float) -> None:
        """One poll per group of platoons on the same lanes; the watchers see it when it changed."""
        for k, (lanes, members, last) in enumerate(self._limit_groups):
            limits = self.kernel.lane_limits(lanes)
            if limits == last:
                continue
            self._limit_groups[k] = (lanes, members, limits)
            for c in members:
                c.watch_limits(time, limits)
            if any(c.profile is not p for (c, _), p in zip(self._live, self._profiles)):
                self._form()

    def _desired_speeds(self, x):
        """v_d(x) and v_d'(x), once for each group of platoons with the same profile."""
        if len(self._profile_groups) == 1:
            profile = self._profile_groups[0][0]
            return profile(x), profile.derivative(x)
        v_d, dv_d = np.empty(x.size), np.empty(x.size)
        for profile, rows in self._profile_groups:
            v_d[rows], dv_d[rows] = profile(x[rows]), profile.derivative(x[rows])
        return v_d, dv_d

    # --- members leaving ------------------------------------------------------------------------
    def leave(self, time: float) -> None:
        """Members that arrived leave their platoons (vanished ones are lost), through each controller."""
        self._hand_states()
        for c, _ in self._live:
            c.leave(time)
        self._form()

    def _hand_states(self) -> None:
        """Give each controller its part of the last state (what its ``leave`` looks at)."""
        st = self.last_state
        for k, (c, _) in enumerate(self._live):
            c.last_state = None if st is None else self.state_of(k)

    def state_of(self, k: int) -> PlatoonState:
        """The last state of the k-th platoon still driving, as its own controller would have it."""
        st = self.last_state
        rows = slice(self._bounds[k], self._bounds[k + 1])
        fb = st.feedback
        return PlatoonState(st.time, st.ids[rows], st.index[rows], st.x[rows], st.speed[rows],
                            st.v_desired[rows], type(fb)(*(a[rows] for a in fb)), st.command_speed[rows],
                            st.headway[rows], st.gap[rows])


def _profile_groups(profiles, bounds) -> list:
    """(profile, rows) for each set of platoons whose profiles are equal (one v_d evaluation each)."""
    groups: list[tuple] = []
    for k, p in enumerate(profiles):
        rows = np.arange(bounds[k], bounds[k + 1])
        for j, (q, r) in enumerate(groups):
            if q is p or (np.array_equal(q.knots_x, p.knots_x) and np.array_equal(q.knots_v, p.knots_v)):
                groups[j] = (q, np.concatenate((r, rows)))
                break
        else:
            groups.append((p, rows))
    if len(groups) == 1:
        groups = [(groups[0][0], slice(None))]
    return groups


def steppers(kernel, controllers) -> list:
    """What a run steps: each run of consecutive controllers :func:`can_batch` takes as one batch, the
    others one by one, in platoon order (so the log keeps its row order)."""
    out: list = []
    for c in controllers:
        if can_batch(c) and out and isinstance(out[-1], list):
            out[-1].append(c)
        elif can_batch(c):
            out.append([c])
        else:
            out.append(c)
    return [PlatoonBatch(kernel, s) if isinstance(s, list) else s for s in out]

"""Delay compensation, radar state estimation and a lossy V2V channel (pure numpy).

A vehicle that senses with a delay of D steps sees, at step k, the state of
step k - D.  :class:`DelayPredictor` turns that stale measurement into an
estimate of the present, so that the switched feedback acts on the present:

* its **own** present state from the delayed one by replaying the
  accelerations it has applied since, which it knows exactly: they are its own
  commands run through the actuator model (:class:`ActuatorModel`:
  saturation, then the first-order lag) and SUMO's position update
  (:func:`replay`);
* its **predecessor's** present state from the delayed one, filtered by
  :class:`RadarKalman` (gap, range rate, own speed), and an estimate of the
  predecessor's accelerations over the delay: the commands the predecessor
  sent over :class:`V2VChannel` when they arrived, else the filter's own
  acceleration estimate.  :attr:`Prediction.source` says which, per vehicle.

Per-vehicle state lives in arrays over the whole platoon, indexed by 0-based
platoon indices (the ``idx`` of :meth:`sumo_platoon.control.options.Sensor.measure`):
a member that leaves only stops being indexed, the others are not disturbed.

The derivation, the assumptions and the noise model are in
``docs/theory/delay-compensation.md``.  No SUMO and nothing else of the
package is imported here.

Units: positions and gaps [m], speeds [m/s], accelerations [m/s^2], times
[s], steps are whole SUMO steps of length dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .options import ControlOptions, grown

#: Source of the predecessor's acceleration over the delay (:attr:`Prediction.source`):
#: nothing ahead (or nothing predicted), the radar filter's estimate, received V2V commands.
SOURCE_NONE, SOURCE_RADAR, SOURCE_V2V = 0, 1, 2
SOURCE_NAMES = np.array(["none", "radar", "v2v"])

#: Standard deviation [m/s^2] of the predecessor's acceleration when a filter starts:
#: a platoon starts near equilibrium, and 1 m/s^2 covers the accelerations of ordinary
#: driving, so the first measurements decide within a few steps.
INITIAL_ACCEL_STD = 1.0

#: Variance floor of a measurement (m^2 or m^2/s^2): a noiseless sensor is a filter that
#: trusts the measurement; the floor keeps the innovation variance positive.
VARIANCE_FLOOR = 1e-12

_NEVER = np.iinfo(np.int64).min // 2   # a step stamp that no real step equals


def delay_steps(delay: float, dt: float) -> int:
    """Whole steps of a delay, rounded as :class:`~sumo_platoon.control.options.Sensor` rounds it.

    Parameters
    ----------
    delay : float
        Delay [s], >= 0.
    dt : float
        Step length [s], > 0.

    Returns
    -------
    int
        ``D = round(delay / dt)``.
    """
    if delay < 0 or dt <= 0:
        raise ValueError(f"delay must be >= 0 and dt > 0, got delay={delay}, dt={dt}")
    return int(round(delay / dt))


# --- the actuator model and the kinematics --------------------------------

@dataclass(frozen=True)
class ActuatorModel:
    """Saturation, then a first-order lag: what a vehicle knows of its own powertrain.

    The same model as :class:`sumo_platoon.control.options.Actuator`.  The
    commanded acceleration c is clipped to ``[-max_decel, max_accel]``, and the
    applied acceleration a follows it by ``tau*a' = sat(c) - a``, integrated
    exactly over a step with c held::

        a_k = a_{k-1} + (sat(c_k) - a_{k-1}) * beta,   beta = 1 - exp(-dt/tau)

    (``beta = 1`` without lag).  ``a_k`` is held over step k.

    Parameters
    ----------
    dt : float
        Step length [s], > 0.
    lag : float
        Time constant tau [s], >= 0 (0: no lag).
    max_accel : float
        Acceleration limit [m/s^2], > 0 (``inf``: none).
    max_decel : float
        Braking limit [m/s^2], a positive number (``inf``: none).
    """

    dt: float
    lag: float
    max_accel: float
    max_decel: float

    def __post_init__(self):
        if not self.dt > 0:
            raise ValueError(f"dt must be > 0 s, got {self.dt}")
        if not self.lag >= 0:
            raise ValueError(f"lag must be >= 0 s, got {self.lag}")
        if not (self.max_accel > 0 and self.max_decel > 0):
            raise ValueError(f"max_accel and max_decel must be > 0 m/s^2 (positive numbers), "
                             f"got {self.max_accel} and {self.max_decel}")

    @property
    def blend(self) -> float:
        """beta = 1 - exp(-dt/tau): the share of the gap to the command closed in one step."""
        return 1.0 - math.exp(-self.dt / self.lag) if self.lag > 0 else 1.0

    def saturate(self, command):
        """sat(c) = clip(c, -max_decel, max_accel) [m/s^2]."""
        return np.clip(command, -self.max_decel, self.max_accel)

    def step(self, accel, command):
        """Applied acceleration of the next step, ``a + (sat(c) - a)*beta`` [m/s^2].

        Parameters
        ----------
        accel : array_like
            Acceleration applied over the previous step, a_{k-1} [m/s^2].
        command : array_like
            Command of this step, c_k [m/s^2].
        """
        return accel + (self.saturate(command) - accel) * self.blend

    def hold(self, accel, command, steps):
        """Applied acceleration ``steps`` steps after ``accel`` with the command held.

        ``a_{s+j} = sat(c) + (a_s - sat(c)) * (1 - beta)**j``: the closed form of
        :meth:`step` repeated j times; ``j = 0`` returns ``accel``.

        Parameters
        ----------
        accel : array_like
            a_s [m/s^2], the acceleration applied over step s.
        command : array_like
            The command held from step s + 1 on [m/s^2].
        steps : array_like of int
            j >= 0.
        """
        c = self.saturate(command)
        return c + (np.asarray(accel, dtype=float) - c) * (1.0 - self.blend) ** np.asarray(steps)


def replay(x0, v0, accel, dt, *, ballistic, steps=None):
    """Position and speed after applying a sequence of accelerations, as SUMO moves.

    With ``a_m`` applied over step m, SUMO's speed is ``v_{m+1} = v_m + a_m*dt``
    and its position ``x_{m+1} = x_m + v_{m+1}*dt`` (Euler, SUMO's default) or
    ``x_m + (v_m + v_{m+1})/2*dt`` (ballistic).  Summed over the j = 1..J most
    recent steps (step m = k - j, J = ``steps``)::

        v_k = v_{k-J} + dt * sum_j a_{k-j}
        x_k = x_{k-J} + J*dt*v_{k-J} + dt**2 * sum_j w_j * a_{k-j},
        w_j = j (Euler)  or  j - 1/2 (ballistic)

    Parameters
    ----------
    x0, v0 : array_like, shape (n,)
        Position [m] and speed [m/s] J steps ago.
    accel : array_like, shape (m, n)
        Accelerations [m/s^2] of the last m steps, oldest first (row m - 1 is
        the step just before the present).
    dt : float
        Step length [s].
    ballistic : bool
        SUMO's ``--step-method.ballistic``.
    steps : array_like of int, shape (n,), optional
        J per vehicle, 0 <= J <= m: only the last J rows are replayed.  By
        default all m.

    Returns
    -------
    x, v : ndarray, shape (n,)
        Present position [m] and speed [m/s].
    """
    accel = np.asarray(accel, dtype=float)
    m = accel.shape[0]
    j = np.arange(m, 0, -1, dtype=float)[:, None]           # steps back from the present
    if steps is None:
        steps = np.full(accel.shape[1:], m)
        a = accel
    else:
        steps = np.asarray(steps)
        a = np.where(j <= steps, accel, 0.0)   # NaN rows outside a vehicle's window drop out
    w = j - 0.5 if ballistic else j
    v = np.asarray(v0, dtype=float) + dt * a.sum(axis=0)
    x = np.asarray(x0, dtype=float) + steps * dt * np.asarray(v0, dtype=float) + dt * dt * (w * a).sum(axis=0)
    return x, v


# --- the V2V channel --------------------------------------------------------

class GilbertElliott:
    """Bursty packet loss: a seeded two-state Markov chain per link.

    Each link is in a good (G) or bad (B) state.  Before each message it moves
    G -> B with probability ``p_good_bad`` and B -> G with ``p_bad_good``; the
    message is then lost with probability ``loss_good`` in G, ``loss_bad`` in
    B.  The chain starts in its stationary law, ``P(B) = pi_B =
    p_gb/(p_gb + p_bg)``, so the mean loss rate is::

        loss_rate = pi_B*loss_bad + (1 - pi_B)*loss_good

    With ``loss_good = 0`` and ``loss_bad = 1`` (Gilbert's model, see
    :meth:`from_loss`) a burst of losses is a sojourn in B, geometric with mean
    ``1/p_bad_good`` messages.

    Every call draws for every link, present or not, so that a link's sequence
    depends only on the seed and the number of calls, not on which other
    vehicles are still in the platoon.

    Parameters
    ----------
    links : int
        Number of links (one per sending vehicle).
    p_good_bad, p_bad_good : float
        Transition probabilities per message, in [0, 1]; ``p_bad_good > 0``.
    loss_good, loss_bad : float
        Loss probability in each state, in [0, 1].
    seed : int
        Seed of the chain.
    """

    def __init__(self, links: int, *, p_good_bad: float, p_bad_good: float, loss_good: float,
                 loss_bad: float, seed: int):
        for name, p in (("p_good_bad", p_good_bad), ("p_bad_good", p_bad_good), ("loss_good", loss_good),
                        ("loss_bad", loss_bad)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
        if p_bad_good == 0:
            raise ValueError("p_bad_good must be > 0: otherwise the bad state never ends")
        self.links = int(links)
        self.p_good_bad, self.p_bad_good = float(p_good_bad), float(p_bad_good)
        self.loss_good, self.loss_bad = float(loss_good), float(loss_bad)
        self.rng = np.random.default_rng(seed)
        self.bad = self.rng.random(self.links) < self.stationary_bad

    @classmethod
    def from_loss(cls, links: int, *, loss_rate: float, burst_length: float, seed: int) -> "GilbertElliott":
        """Gilbert's model (no loss in G, all lost in B) with a mean loss rate and burst length.

        ``p_bad_good = 1/burst_length`` and ``p_good_bad = loss_rate*p_bad_good/(1 - loss_rate)``,
        so that ``pi_B = loss_rate``.

        Parameters
        ----------
        links : int
            Number of links.
        loss_rate : float
            Long-run share of messages lost, in [0, 1).
        burst_length : float
            Mean number of consecutive messages lost in a burst, >= 1.
        seed : int
            Seed of the chain.
        """
        if not 0.0 <= loss_rate < 1.0:
            raise ValueError(f"loss_rate must be in [0, 1), got {loss_rate}")
        if not burst_length >= 1.0:
            raise ValueError(f"burst_length must be >= 1 message, got {burst_length}")
        p_bg = 1.0 / burst_length
        p_gb = loss_rate * p_bg / (1.0 - loss_rate)
        if p_gb > 1.0:
            raise ValueError(f"loss_rate {loss_rate} with burst_length {burst_length} needs "
                             f"p_good_bad = {p_gb:.3g} > 1: lengthen the bursts")
        return cls(links, p_good_bad=p_gb, p_bad_good=p_bg, loss_good=0.0, loss_bad=1.0, seed=seed)

    @property
    def stationary_bad(self) -> float:
        """pi_B = p_gb / (p_gb + p_bg): the long-run share of messages sent in the bad state."""
        return self.p_good_bad / (self.p_good_bad + self.p_bad_good)

    @property
    def loss_rate(self) -> float:
        """Mean loss rate pi_B*loss_bad + (1 - pi_B)*loss_good."""
        pb = self.stationary_bad
        return pb * self.loss_bad + (1.0 - pb) * self.loss_good

    def grow(self, links: int) -> None:
        """Room for ``links`` links; each new one starts in the stationary law."""
        more = int(links) - self.links
        if more > 0:
            self.bad = np.concatenate((self.bad, self.rng.random(more) < self.stationary_bad))
            self.links = int(links)

    def draw(self, idx) -> np.ndarray:
        """Advance the links ``idx`` by one message and say which messages are lost.

        Parameters
        ----------
        idx : array_like of int
            0-based links that send now.

        Returns
        -------
        ndarray of bool, shape (len(idx),)
            True where the message is lost.
        """
        idx = np.asarray(idx, dtype=np.intp)
        u = self.rng.random((2, self.links))
        bad = self.bad[idx]
        bad ^= u[0, idx] < np.where(bad, self.p_bad_good, self.p_good_bad)
        self.bad[idx] = bad
        return u[1, idx] < np.where(bad, self.loss_bad, self.loss_good)


class Delivery(NamedTuple):
    """Messages that arrive at one step, one entry per message.

    Attributes
    ----------
    sender : ndarray of int
        0-based platoon index of the sending vehicle.
    send_step : ndarray of int
        Step at which it was sent.
    command : ndarray
        The sender's command of that step, c_s [m/s^2].
    accel : ndarray
        The acceleration the sender applied over that step, a_s [m/s^2] (its
        actuator model's value).
    """

    sender: np.ndarray
    send_step: np.ndarray
    command: np.ndarray
    accel: np.ndarray


class V2VChannel:
    """Each vehicle's command to its follower: a message rate, a latency, bursty loss.

    A vehicle sends at the steps ``s`` with ``s % period == 0``, ``period =
    max(1, round(1/(rate*dt)))``; a message that is not lost arrives ``L =
    max(1, ceil(latency/dt))`` steps later.  L is at least one step because all
    vehicles decide at once: a command is sent after the step's decisions and
    can be used from the next step on.

    Call :meth:`deliver` once at the start of every step (before the
    prediction) and :meth:`send` once at its end (after the command).

    Parameters
    ----------
    links : int
        Number of vehicles that send (the platoon's size).
    dt : float
        Step length [s].
    rate : float
        Message rate [Hz], > 0.
    latency : float
        Transmission latency [s], >= 0.
    loss : GilbertElliott or None
        Loss model; None: nothing is lost.
    """

    def __init__(self, links: int, dt: float, *, rate: float, latency: float, loss: GilbertElliott | None):
        if not (rate > 0 and latency >= 0 and dt > 0):
            raise ValueError(f"rate must be > 0 Hz, latency >= 0 s and dt > 0 s, got {rate}, {latency}, {dt}")
        self.links = int(links)
        self.dt = float(dt)
        self.period = max(1, int(round(1.0 / (rate * dt))))
        self.latency_steps = max(1, math.ceil(latency / dt - 1e-9))
        self.loss = loss
        slots = self.latency_steps + 1
        self._arrival = np.full((slots, self.links), _NEVER, dtype=np.int64)
        self._command = np.zeros((slots, self.links))
        self._accel = np.zeros((slots, self.links))

    def grow(self, links: int) -> None:
        """Room for ``links`` sending vehicles (the loss model's links too)."""
        if links > self.links:
            self._arrival = grown(self._arrival, links, _NEVER, axis=1)
            self._command = grown(self._command, links, 0.0, axis=1)
            self._accel = grown(self._accel, links, 0.0, axis=1)
            self.links = int(links)
        if self.loss is not None:
            self.loss.grow(links)

    def clear(self, idx) -> None:
        """The senders ``idx`` start afresh: what they had in flight is dropped."""
        self._arrival[:, idx] = _NEVER

    def send(self, step: int, idx, command, accel) -> np.ndarray:
        """Send the vehicles' commands of ``step`` (if it is a message step).

        Parameters
        ----------
        step : int
            Current step.
        idx : array_like of int
            0-based platoon indices of the senders.
        command : array_like
            Their commands c [m/s^2].
        accel : array_like
            The accelerations they apply over this step [m/s^2].

        Returns
        -------
        ndarray of bool, shape (len(idx),)
            True where a message was sent and lost (all False on a step without messages).
        """
        idx = np.asarray(idx, dtype=np.intp)
        if step % self.period:
            return np.zeros(idx.size, dtype=bool)
        lost = self.loss.draw(idx) if self.loss is not None else np.zeros(idx.size, dtype=bool)
        ok = idx[~lost]
        slot = (step + self.latency_steps) % self._arrival.shape[0]
        self._arrival[slot, ok] = step + self.latency_steps
        self._command[slot, ok] = np.asarray(command, dtype=float)[~lost]
        self._accel[slot, ok] = np.asarray(accel, dtype=float)[~lost]
        return lost

    def deliver(self, step: int) -> Delivery:
        """The messages that arrive at ``step``.

        Returns
        -------
        Delivery
        """
        slot = step % self._arrival.shape[0]
        sender = np.flatnonzero(self._arrival[slot] == step)
        return Delivery(sender, np.full(sender.size, step - self.latency_steps, dtype=np.int64),
                        self._command[slot, sender].copy(), self._accel[slot, sender].copy())


# --- the radar filter -------------------------------------------------------

class RadarEstimate(NamedTuple):
    """What :class:`RadarKalman` estimates, per vehicle, at its measurements' time.

    Attributes
    ----------
    gap : ndarray
        d = x_ahead - x [m] (front to front, as the measurement).
    speed_ahead : ndarray
        Predecessor's speed v_p [m/s].
    accel_ahead : ndarray
        Predecessor's acceleration a_p [m/s^2].
    speed : ndarray
        Own speed v [m/s].
    """

    gap: np.ndarray
    speed_ahead: np.ndarray
    accel_ahead: np.ndarray
    speed: np.ndarray


class RadarKalman:
    """Kalman filter of gap, predecessor speed and acceleration, and own speed, per vehicle.

    State ``s = [d, v_p, a_p, v]`` (gap [m], predecessor speed [m/s] and
    acceleration [m/s^2], own speed [m/s]); input: the own applied acceleration
    a of the step, known from the actuator model.  With SUMO's update
    (c = 1 for Euler, 1/2 for ballistic)::

        d'   = d + dt*v_p + c*dt**2*a_p - dt*v - c*dt**2*a
        v_p' = v_p + dt*a_p
        a_p' = a_p + w_p          Var(w_p) = jerk_psd*dt
        v'   = v + dt*a + w_v     Var(w_v) = model_accel_psd*dt

    i.e. ``s' = F s + B a + w`` with ``Q = diag(0, 0, jerk_psd*dt, model_accel_psd*dt)``.
    The predecessor's acceleration is a random walk (its jerk is white noise of
    spectral density ``jerk_psd``); the own speed moves by the known
    acceleration plus what the actuator model misses.

    Measurements ``z = H s + r``, ``R = diag(gap_noise**2, speed_noise**2, speed_noise**2)``:

    * ``range_rate=True`` (a radar): gap d, range rate v_p - v, own speed v;
    * ``range_rate=False`` (today's :class:`~sumo_platoon.control.options.Sensor`,
      two independently noisy speeds): gap d, v_p, v.

    Gap and range rate are used only for vehicles with a predecessor.  The
    three components are independent, so they are applied one after the other
    (scalar updates, Joseph form, vectorized over vehicles).

    Parameters
    ----------
    vehicles : int
        Platoon size n (state arrays are indexed by 0-based platoon index).
    dt : float
        Step length [s].
    gap_noise : float
        Standard deviation of the measured gap [m], >= 0.
    speed_noise : float
        Standard deviation of the measured speeds or range rate [m/s], >= 0.
    jerk_psd : float
        Spectral density q_j of the predecessor's jerk [m^2/s^5], >= 0: the
        variance of its acceleration change over a time t is ``q_j*t``.
    model_accel_psd : float
        Spectral density q_a of the own acceleration the actuator model misses
        [m^2/s^3], >= 0 (0 when the model is exact; a small value keeps the
        own-speed measurement in use).
    ballistic : bool
        SUMO's position update.
    range_rate : bool
        The second measurement is the range rate (True) or the predecessor's speed (False).
    """

    def __init__(self, vehicles: int, dt: float, *, gap_noise: float, speed_noise: float, jerk_psd: float,
                 model_accel_psd: float, ballistic: bool, range_rate: bool):
        for name, v in (("gap_noise", gap_noise), ("speed_noise", speed_noise), ("jerk_psd", jerk_psd),
                        ("model_accel_psd", model_accel_psd)):
            if not v >= 0:
                raise ValueError(f"{name} must be >= 0, got {v}")
        self.n = int(vehicles)
        self.dt = float(dt)
        self.ballistic = bool(ballistic)
        self.range_rate = bool(range_rate)
        c = 0.5 if ballistic else 1.0
        self.F = np.array([[1.0, dt, c * dt * dt, -dt],
                           [0.0, 1.0, dt, 0.0],
                           [0.0, 0.0, 1.0, 0.0],
                           [0.0, 0.0, 0.0, 1.0]])
        self.B = np.array([-c * dt * dt, 0.0, 0.0, dt])
        self.Q = np.diag([0.0, 0.0, jerk_psd * dt, model_accel_psd * dt])
        self.H = np.array([[1.0, 0.0, 0.0, 0.0],
                           [0.0, 1.0, 0.0, -1.0 if range_rate else 0.0],
                           [0.0, 0.0, 0.0, 1.0]])
        self.R = np.maximum(np.array([gap_noise, speed_noise, speed_noise]) ** 2, VARIANCE_FLOOR)
        self.state = np.zeros((self.n, 4))
        self.cov = np.zeros((self.n, 4, 4))
        self.ready = np.zeros(self.n, dtype=bool)
        self.has_ahead = np.zeros(self.n, dtype=bool)

    def grow(self, vehicles: int) -> None:
        """Room for ``vehicles`` places (the new ones not ready)."""
        self.state = grown(self.state, vehicles, 0.0)
        self.cov = grown(self.cov, vehicles, 0.0)
        self.ready = grown(self.ready, vehicles, False)
        self.has_ahead = grown(self.has_ahead, vehicles, False)
        self.n = max(self.n, int(vehicles))

    def reset(self, idx) -> None:
        """Forget the vehicles ``idx`` (a new predecessor): the next measurement restarts them."""
        self.ready[np.asarray(idx, dtype=np.intp)] = False

    def initialize(self, idx, gap, relative_speed, speed, has_ahead) -> None:
        """Start the filters of ``idx`` from one measurement (a_p = 0 +- INITIAL_ACCEL_STD).

        Parameters are those of :meth:`step` without the acceleration.
        """
        idx = np.asarray(idx, dtype=np.intp)
        rg, rr, rv = self.R
        s = np.zeros((idx.size, 4))
        s[:, 0] = gap
        s[:, 1] = np.asarray(relative_speed) + speed
        s[:, 3] = speed
        P = np.zeros((idx.size, 4, 4))
        P[:, 0, 0] = rg
        # v_p = v_m + rr_m (radar) shares the own speed's noise; from two speeds it does not
        P[:, 1, 1] = rr + rv if self.range_rate else rr
        P[:, 1, 3] = P[:, 3, 1] = rv if self.range_rate else 0.0
        P[:, 2, 2] = INITIAL_ACCEL_STD ** 2
        P[:, 3, 3] = rv
        self.state[idx], self.cov[idx] = s, P
        self.ready[idx] = True
        self._clear_ahead(idx, has_ahead)

    def predict(self, idx, accel) -> None:
        """Time update over one step: ``s = F s + B a``, ``P = F P F^T + Q``.

        Parameters
        ----------
        idx : array_like of int
            0-based platoon indices.
        accel : array_like
            Own acceleration applied over the step [m/s^2].
        """
        idx = np.asarray(idx, dtype=np.intp)
        self.state[idx] = self.state[idx] @ self.F.T + np.asarray(accel, dtype=float)[:, None] * self.B
        self.cov[idx] = self.F @ self.cov[idx] @ self.F.T + self.Q

    def update(self, idx, gap, relative_speed, speed, has_ahead) -> None:
        """Measurement update (three scalar Joseph-form updates, vectorized over vehicles).

        For each component z_j with row h_j and variance r_j::

            S = h P h^T + r_j,   K = P h^T / S,   s += K (z_j - h s),
            P = (I - K h) P (I - K h)^T + r_j K K^T

        Parameters
        ----------
        idx : array_like of int
            0-based platoon indices.
        gap : array_like
            Measured gap x_ahead - x [m] (NaN or anything where ``has_ahead`` is False).
        relative_speed : array_like
            Measured v_p - v [m/s] (the range rate, or the difference of the two measured speeds).
        speed : array_like
            Measured own speed [m/s].
        has_ahead : array_like of bool
            True where the vehicle has a predecessor.
        """
        idx = np.asarray(idx, dtype=np.intp)
        has = np.asarray(has_ahead, dtype=bool)
        speed = np.asarray(speed, dtype=float)
        second = relative_speed if self.range_rate else np.asarray(relative_speed, dtype=float) + speed
        self.state[idx], self.cov[idx] = scalar_updates(self.state[idx], self.cov[idx], (
            (self.H[0], self.R[0], gap, has), (self.H[1], self.R[1], second, has), (self.H[2], self.R[2], speed, None)))
        self._clear_ahead(idx, has)

    def step(self, idx, accel, gap, relative_speed, speed, has_ahead) -> None:
        """One new measurement: start the filters not ready, move the others on and update them.

        Parameters
        ----------
        idx : array_like of int
            0-based platoon indices.
        accel : array_like
            Own acceleration applied over the step before the measurement [m/s^2].
        gap, relative_speed, speed, has_ahead
            As in :meth:`update`.
        """
        idx = np.asarray(idx, dtype=np.intp)
        fresh = ~self.ready[idx]
        args = [np.asarray(a) for a in (gap, relative_speed, speed, has_ahead)]
        if fresh.any():
            self.initialize(idx[fresh], *(a[fresh] for a in args))
        go = ~fresh
        if go.any():
            self.predict(idx[go], np.asarray(accel, dtype=float)[go])
            self.update(idx[go], *(a[go] for a in args))

    def estimate(self, idx) -> RadarEstimate:
        """The estimates of the vehicles ``idx`` (NaN for the predecessor of a vehicle without one)."""
        idx = np.asarray(idx, dtype=np.intp)
        s = np.where(self.has_ahead[idx, None], self.state[idx], np.nan)
        return RadarEstimate(s[:, 0], s[:, 1], s[:, 2], self.state[idx, 3])

    def _clear_ahead(self, idx, has_ahead) -> None:
        # nothing ahead: the predecessor part is undefined; hold it at 0 (not NaN: F mixes
        # it into nothing of the own speed, but 0*NaN would) with a bounded covariance
        has = np.asarray(has_ahead, dtype=bool)
        self.has_ahead[idx] = has
        none = idx[~has]
        if none.size:
            self.state[none, :3] = 0.0
            self.cov[none, :3, :] = 0.0
            self.cov[none, :, :3] = 0.0
            self.cov[none, 0, 0] = self.cov[none, 1, 1] = self.cov[none, 2, 2] = 1.0


def scalar_updates(s, P, components):
    """Kalman measurement updates of states ``s`` (n, 4) and covariances ``P`` (n, 4, 4), one scalar component
    after the other, Joseph form; ``components``: (row h, variance r, measurements z, where to use them or
    None for everywhere).  Returns the updated s and P."""
    eye = np.eye(4)
    for h, r, z, use in components:
        Ph = P @ h
        S = Ph @ h + r
        K = Ph / S[:, None]
        innovation = np.asarray(z, dtype=float) - s @ h
        if use is not None:
            K = np.where(use[:, None], K, 0.0)
            innovation = np.where(use, innovation, 0.0)
        s = s + K * innovation[:, None]
        A = eye - K[:, :, None] * h[None, None, :]
        P = A @ P @ A.transpose(0, 2, 1) + r * K[:, :, None] * K[:, None, :]
    return s, P


# --- the predictor ----------------------------------------------------------

class Prediction(NamedTuple):
    """The predicted present, per vehicle, in the shape the law takes.

    Attributes
    ----------
    x, y : ndarray
        Own position [m] and speed [m/s] now.
    x_ahead, y_ahead : ndarray
        Predecessor's position [m] and speed [m/s] now; NaN where there is none.
    accel_ahead : ndarray
        Predecessor's acceleration over the present step as estimated [m/s^2]
        (the V2V command's model response, or the filter's a_p); NaN where none.
    source : ndarray of int8
        :data:`SOURCE_NONE` (no predecessor), :data:`SOURCE_RADAR` (its
        accelerations over the delay taken as the filter's estimate) or
        :data:`SOURCE_V2V` (reconstructed from received commands).
    """

    x: np.ndarray
    y: np.ndarray
    x_ahead: np.ndarray
    y_ahead: np.ndarray
    accel_ahead: np.ndarray
    source: np.ndarray


class Received:
    """The V2V messages a platoon's vehicles heard, by sender and send step (a ring of ``slots`` steps).

    Parameters
    ----------
    links : int
        Number of senders (vehicle places).
    slots : int
        Send steps remembered: the predictor's window, the channel's period and latency.
    channel : V2VChannel
        The channel the messages come over (its period and latency).
    actuator : ActuatorModel
        The senders' actuator model (a message's command is held through it).
    """

    def __init__(self, links: int, slots: int, channel: V2VChannel, actuator: ActuatorModel):
        self.slots = int(slots)
        self.period, self.latency_steps = channel.period, channel.latency_steps
        self.actuator = actuator
        self.step = np.full((self.slots, links), _NEVER, dtype=np.int64)
        self.command = np.zeros((self.slots, links))
        self.accel = np.zeros((self.slots, links))

    def grow(self, links: int) -> None:
        self.step = grown(self.step, links, _NEVER, axis=1)
        self.command = grown(self.command, links, 0.0, axis=1)
        self.accel = grown(self.accel, links, 0.0, axis=1)

    def clear(self, idx) -> None:
        """Forget what the senders ``idx`` sent (a new vehicle in their places)."""
        self.step[:, idx] = _NEVER

    def listen(self, delivery: Delivery) -> None:
        """Remember the messages that arrived, by sender and send step."""
        if delivery.sender.size == 0:
            return
        slot = delivery.send_step % self.slots
        self.step[slot, delivery.sender] = delivery.send_step
        self.command[slot, delivery.sender] = delivery.command
        self.accel[slot, delivery.sender] = delivery.accel

    def window(self, k: int, D: int, sender, age):
        """Predecessor accelerations over the window of steps k - D .. k - 1 from received messages, and where
        they are complete (see :class:`DelayPredictor`).

        Returns (accel of shape (D, m), oldest first; accel over the present step; ok of shape (m,)).
        """
        hm, period, L = self.slots, self.period, self.latency_steps
        sent = np.arange(k - hm + 1, k)                              # candidate send steps, oldest first
        slot = sent % hm
        valid = self.step[slot][:, sender] == sent[:, None]
        latest = np.maximum.accumulate(np.where(valid, sent[:, None], -1), axis=0)
        # the present step: the latest message of all must be as fresh as a lossless channel makes
        # it (for D >= 1 the window's last step, j = 1, checks the same; for D = 0 this alone decides)
        u_now = latest[-1]
        ok = (u_now >= 0) & (k - u_now <= period - 1 + L)
        a_now = self.actuator.hold(self.accel[u_now % hm, sender], self.command[u_now % hm, sender],
                                   np.maximum(k - u_now, 0))
        if D == 0:
            return np.zeros((0, sender.size)), a_now, ok
        j = np.arange(D, 0, -1)                                      # window step m = k - j
        u = latest[(k - j) - (k - hm + 1)]                           # latest message sent at or before m
        stale = (k - j)[:, None] - u
        allowed = (period - 1 + np.maximum(0, L - j))[:, None]
        in_window = j[:, None] <= age[None, :]
        ok &= np.all(~in_window | ((u >= 0) & (stale <= allowed)), axis=0)
        slot_u = u % hm
        acc = self.actuator.hold(self.accel[slot_u, sender], self.command[slot_u, sender], np.maximum(stale, 0))
        return acc, a_now, ok


class DelayPredictor:
    """Each vehicle's present state and its predecessor's, from measurements D steps old.

    At step k the measurement (x, y, x_ahead, y_ahead) is that of step
    s = k - J, where J = min(D, steps recorded so far) (the way
    :class:`~sumo_platoon.control.options.Sensor` fills its delay line at the start).
    The predictor

    1. feeds a new measurement to :class:`RadarKalman` (time update with the own
       acceleration of step s - 1, then the measurement update), which gives
       d, v_p, a_p and v at step s;
    2. replays its own accelerations a_{s}, ..., a_{k-1} (its commands through
       :class:`ActuatorModel`) with :func:`replay`: own x and y at step k;
    3. replays the predecessor from (x_s + d, v_p) with accelerations
       a_p,{s..k-1}: those rebuilt from received V2V messages when every message
       expected over the window arrived (:data:`SOURCE_V2V`), else a_p held
       constant (:data:`SOURCE_RADAR`).

    A message sent at step u carries (c_u, a_u); for a window step m after the
    latest message u <= m the predecessor's acceleration is its model response
    with c_u held, ``a_m = sat(c_u) + (a_u - sat(c_u))*(1 - beta)**(m - u)``
    (the platoon's vehicles share one actuator model).  V2V is used when, for
    every window step m = k - j, the latest message u <= m is no older than a
    lossless channel allows, ``m - u <= period - 1 + max(0, L - j)``.

    :class:`~sumo_platoon.control.estimate.Estimator` calls it, with the sensor and the channel, once a step.

    Parameters
    ----------
    vehicles : int
        Platoon size n.
    delay : float
        Sensor delay [s]; D = :func:`delay_steps` (delay, dt).
    actuator : ActuatorModel
        The vehicles' actuator model (its dt is the step length).
    kalman : RadarKalman
        The filter of the delayed measurements (same dt; its ``ballistic``
        is the position update used here).
    v2v : V2VChannel or None
        The channel whose messages :meth:`listen` receives (for its period and
        latency); None: radar only.
    """

    def __init__(self, vehicles: int, delay: float, actuator: ActuatorModel, kalman: RadarKalman,
                 v2v: V2VChannel | None = None):
        if kalman.dt != actuator.dt or (v2v is not None and v2v.dt != actuator.dt):
            raise ValueError(f"one step length for the actuator model ({actuator.dt} s), the filter "
                             f"({kalman.dt} s) and the channel ({None if v2v is None else v2v.dt} s)")
        if kalman.n != vehicles:
            raise ValueError(f"the filter has {kalman.n} vehicles, the predictor {vehicles}")
        self.n = int(vehicles)
        self.dt = actuator.dt
        self.ballistic = kalman.ballistic
        self.steps = delay_steps(delay, self.dt)
        self.actuator = actuator
        self.kalman = kalman
        self.v2v = v2v
        self.k = 0                                        # steps recorded so far
        self._h = self.steps + 2                          # own history: window plus the filter's input
        self.applied = np.zeros((self._h, self.n))        # own applied acceleration by step (ring)
        self.ahead = np.full((self._h, self.n), -1)       # predecessor index by step (ring)
        self.lag_state = np.zeros(self.n)                 # a_{k-1} of the own model
        self.seen = np.zeros(self.n, dtype=np.int64)      # steps recorded per vehicle
        self.stamp = np.full(self.n, -1, dtype=np.int64)  # step of the last measurement filtered
        self.following = np.full(self.n, -1)              # predecessor the filter follows
        self._sender = np.full((self._h, self.n), -1)     # V2V link of the predecessor by step (ring)
        self.received = None if v2v is None else \
            Received(self.n, self.steps + v2v.period + v2v.latency_steps + 1, v2v, actuator)

    def grow(self, vehicles: int) -> None:
        """Room for ``vehicles`` places (its filter's too)."""
        if vehicles <= self.n:
            return
        self.kalman.grow(vehicles)
        self.applied = grown(self.applied, vehicles, 0.0, axis=1)
        self.ahead = grown(self.ahead, vehicles, -1, axis=1)
        self._sender = grown(self._sender, vehicles, -1, axis=1)
        self.lag_state = grown(self.lag_state, vehicles, 0.0)
        self.seen = grown(self.seen, vehicles, 0)
        self.stamp = grown(self.stamp, vehicles, -1)
        self.following = grown(self.following, vehicles, -1)
        if self.received is not None:
            self.received.grow(vehicles)
        self.n = int(vehicles)

    def clear(self, idx, sent: bool = True) -> None:
        """The places ``idx`` start afresh: no delay recorded yet, the filter restarts; with ``sent`` (a new
        vehicle in them, not just a new vehicle ahead of them) no message they sent is remembered."""
        idx = np.asarray(idx, dtype=np.intp)
        self.seen[idx] = 0
        self.stamp[idx] = -1
        self.following[idx] = -1
        self.kalman.reset(idx)
        if sent and self.received is not None:
            self.received.clear(idx)

    def listen(self, delivery: Delivery) -> None:
        """Remember the messages that arrived (what :meth:`V2VChannel.deliver` returned for this step, before
        :meth:`predict`)."""
        if self.received is not None:
            self.received.listen(delivery)

    def predict(self, idx, x, y, x_ahead, y_ahead, ahead=None, sender=None) -> Prediction:
        """The present state of the vehicles ``idx`` and of their predecessors.

        Parameters
        ----------
        idx : array_like of int, shape (m,)
            0-based platoon indices of the members, leader first.
        x, y, x_ahead, y_ahead : array_like, shape (m,)
            The delayed measurements [m, m/s, m, m/s] (as Sensor.measure returns
            them; NaN ahead where there is no predecessor).
        ahead : array_like of int, shape (m,), optional
            0-based index of each member's predecessor, -1 for none; by default
            the member before it in ``idx``.  Any number >= 0 that names the
            predecessor will do (a change of it restarts the filter).
        sender : array_like of int, shape (m,), optional
            The V2V link (0-based place) of each member's predecessor, -1 where
            it sends nothing (a vehicle that is not ours); by default ``ahead``.

        Returns
        -------
        Prediction
        """
        idx = np.asarray(idx, dtype=np.intp)
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        x_ahead, y_ahead = np.asarray(x_ahead, dtype=float), np.asarray(y_ahead, dtype=float)
        if ahead is None:
            ahead = np.concatenate(([-1], idx[:-1]))[:idx.size]
        self.ahead[self.k % self._h, idx] = ahead
        if sender is not None:
            self._sender[self.k % self._h, idx] = sender
        age = np.minimum(self.seen[idx], self.steps)
        stamp = self.k - age
        # the predecessor as it was at the measurement's step (the sensor saw that one);
        # a filter that followed another vehicle restarts
        ahead_then = self.ahead[stamp % self._h, idx]
        has = (ahead_then >= 0) & np.isfinite(x_ahead) & np.isfinite(y_ahead)
        ahead_then = np.where(has, ahead_then, -1)
        kf = self.kalman
        changed = kf.ready[idx] & (self.following[idx] != ahead_then)
        if changed.any():
            kf.reset(idx[changed])
        self.following[idx] = ahead_then
        new = (stamp > self.stamp[idx]) | ~kf.ready[idx]
        if new.any():
            own_before = self.applied[(stamp - 1) % self._h, idx]   # used only by filters already running
            kf.step(idx[new], own_before[new], (x_ahead - x)[new], (y_ahead - y)[new], y[new], has[new])
        self.stamp[idx] = stamp
        est = kf.estimate(idx)

        D = self.steps
        rows = (self.k - np.arange(D, 0, -1)) % self._h            # steps k-D .. k-1
        own = self.applied[rows][:, idx]
        x_now, y_now = replay(x, est.speed, own, self.dt, ballistic=self.ballistic, steps=age)

        accel = np.broadcast_to(est.accel_ahead, (D, idx.size))
        accel_now = est.accel_ahead
        source = np.where(has, SOURCE_RADAR, SOURCE_NONE).astype(np.int8)
        if self.v2v is not None and has.any():
            link = ahead_then if sender is None else np.where(has, self._sender[stamp % self._h, idx], -1)
            sends = has & (link >= 0)
            v2v_accel, v2v_now, ok = self.received.window(self.k, self.steps, np.where(sends, link, 0), age)
            ok &= sends
            accel = np.where(ok, v2v_accel, accel)
            accel_now = np.where(ok, v2v_now, accel_now)
            source[ok] = SOURCE_V2V
        xa_now, ya_now = replay(x + est.gap, est.speed_ahead, accel, self.dt, ballistic=self.ballistic,
                                steps=age)
        return Prediction(x_now, y_now, xa_now, ya_now, accel_now, source)

    def record(self, idx, command, applied=None) -> np.ndarray:
        """Run this step's commands c_k [m/s^2] of the places ``idx`` through the actuator model and remember the
        result, a_k [m/s^2] (returned: the value to send over V2V).  Call once per step, after :meth:`predict`.

        ``applied``: the acceleration really applied, when the vehicle knows it better than its model (SUMO's
        speed clipped at 0); by default the model's ``a_k = a_{k-1} + (sat(c_k) - a_{k-1})*beta``.
        """
        idx = np.asarray(idx, dtype=np.intp)
        a = self.actuator.step(self.lag_state[idx], np.asarray(command, dtype=float))
        if applied is not None:
            a = np.asarray(applied, dtype=float)
        self.lag_state[idx] = a
        self.applied[self.k % self._h, idx] = a
        self.seen[idx] += 1
        self.k += 1
        return a


def predictor_for(vehicles: int, options: ControlOptions, dt: float) -> tuple[DelayPredictor, V2VChannel | None]:
    """The predictor (and the V2V channel, if any) of a platoon of ``vehicles`` under ``options``.

    The actuator model is the platoon's own (saturation and lag of the
    options); the filter takes the sensor's noise as its measurement noise and
    the options' ``jerk_psd``, ``model_accel_psd`` as its process noise, and
    reads the predecessor's speed as the sensor measures it (not a range rate).
    """
    actuator = ActuatorModel(dt, options.lag, options.max_accel, options.max_decel)
    kalman = RadarKalman(vehicles, dt, gap_noise=options.gap_noise, speed_noise=options.speed_noise,
                         jerk_psd=options.jerk_psd, model_accel_psd=options.model_accel_psd,
                         ballistic=options.ballistic, range_rate=False)
    channel = None
    if options.v2v is not None:
        v = options.v2v
        loss = GilbertElliott.from_loss(vehicles, loss_rate=v.loss_rate, burst_length=v.burst_length, seed=v.seed) \
            if v.loss_rate > 0 else None
        channel = V2VChannel(vehicles, dt, rate=v.rate, latency=v.latency, loss=loss)
    return DelayPredictor(vehicles, options.delay, actuator, kalman, channel), channel

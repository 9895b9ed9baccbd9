"""The desired speed profile v_d(x) along a route, made Lipschitz.

Pure numpy: a profile is a piecewise linear function of the route coordinate
x [m], stored as knots, evaluated (with its derivative) on whole arrays.

Construction rule (the scenario's ``[profile] ramp_length`` L [m]): every
change of the speed limit by dv becomes a linear ramp of length L (slope
|dv|/L).  A drop ends where the lower limit begins, so the platoon enters the
zone already at the new limit; a rise starts where the lower limit ends.
Where limit changes are closer together than a ramp, v_d is the lowest of the
ramps, so it never exceeds any limit along the route.  The theorem needs
the Lipschitz constant M (the steepest ramp) below 1/T.

When a limit changes during a run, :class:`BlendedProfile` moves v_d from
the old profile to the rebuilt one over a given time: v_d(x, t).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ProfileError(ValueError):
    """A speed profile that cannot be built or breaks the theorem's condition."""


@dataclass(frozen=True)
class SpeedProfile:
    """Piecewise linear v_d(x) through knots ``(knots_x[j], knots_v[j])``.

    Constant beyond the first and last knot.  ``v_d'(x)`` is the slope of the
    piece that starts at or before x (right derivative at a knot).
    """

    knots_x: np.ndarray  # [m], strictly increasing
    knots_v: np.ndarray  # [m/s]

    def __post_init__(self):
        kx = np.asarray(self.knots_x, dtype=float)
        kv = np.asarray(self.knots_v, dtype=float)
        if kx.ndim != 1 or kx.shape != kv.shape or kx.size == 0:
            raise ProfileError("profile knots must be two 1-D arrays of equal, non-zero length")
        if np.any(np.diff(kx) <= 0):
            raise ProfileError("profile knots must be strictly increasing in x")
        object.__setattr__(self, "knots_x", kx)
        object.__setattr__(self, "knots_v", kv)
        # slope of piece j is between knot j and j+1; pad with 0 on both ends
        slopes = np.diff(kv) / np.diff(kx) if kx.size > 1 else np.empty(0)
        object.__setattr__(self, "_slopes", np.concatenate(([0.0], slopes, [0.0])))

    def __call__(self, x):
        """v_d(x) [m/s] for an array of route positions [m]."""
        return np.interp(x, self.knots_x, self.knots_v)

    def derivative(self, x):
        """v_d'(x) [1/s]: right derivative, 0 outside the knots."""
        return self._slopes[np.searchsorted(self.knots_x, x, side="right")]

    @property
    def lipschitz(self) -> float:
        """Lipschitz constant M of v_d [(m/s)/m = 1/s]: the steepest piece."""
        return float(np.max(np.abs(self._slopes)))

    @property
    def v_min(self) -> float:
        """inf v_d [m/s]."""
        return float(self.knots_v.min())

    @property
    def v_max(self) -> float:
        """sup v_d [m/s]."""
        return float(self.knots_v.max())

    def check_theorem(self, time_headway: float) -> None:
        """Raise :class:`ProfileError` unless M < 1/T (the theorem's assumption)."""
        M = self.lipschitz
        if M * time_headway >= 1.0:
            raise ProfileError(
                f"speed profile slope M = {M:.4g} 1/s is not below 1/T = {1.0 / time_headway:.4g} 1/s "
                f"(T = {time_headway:g} s): lengthen [profile] ramp_length"
            )

    @classmethod
    def constant(cls, speed: float) -> "SpeedProfile":
        return cls(np.array([0.0]), np.array([float(speed)]))

    @classmethod
    def from_limits(cls, starts, ends, limits, ramp_length: float) -> "SpeedProfile":
        """Build v_d from stretches of constant speed limit.

        Parameters
        ----------
        starts, ends : array_like
            Route coordinates [m] where each stretch begins and ends, in route
            order; gaps between stretches (junction lanes) carry no limit.
        limits : array_like
            Speed limit of each stretch [m/s].
        ramp_length : float
            Length L [m] of the ramp that replaces each change of limit; 0 only
            when there is no change at all.
        """
        a = np.asarray(starts, dtype=float)
        b = np.asarray(ends, dtype=float)
        v = np.asarray(limits, dtype=float)
        if not (a.shape == b.shape == v.shape) or a.size == 0:
            raise ProfileError("need at least one stretch with a start, an end and a limit")
        if np.any(b < a) or np.any(a[1:] < b[:-1] - 1e-9):
            raise ProfileError("stretches must be ordered along the route and not overlap")
        if np.any(v <= 0):
            raise ProfileError("speed limits must be positive")
        a, b, v = _merge_equal(a, b, v)
        if v.size == 1:
            return cls(np.array([a[0]]), np.array([v[0]]))
        if not ramp_length > 0:
            raise ProfileError("the speed limit changes along the route: [profile] ramp_length must be > 0 m")

        # Each stretch k is a "cone": v_k on [a_k, b_k], rising away from it with
        # the slope of the ramp to its neighbour on that side (if the neighbour
        # is higher), +inf otherwise.  v_d is the lower envelope of the cones.
        n = v.size
        left = np.r_[np.inf, v[:-1]]   # limit of the stretch before
        right = np.r_[v[1:], np.inf]
        s_left = np.where(left > v, (left - v) / ramp_length, np.inf)
        s_right = np.where(right > v, (right - v) / ramp_length, np.inf)

        # candidate knots: stretch ends, ramp ends, pairwise line intersections
        cand = [a, b, a - ramp_length, b + ramp_length]
        # lines v = c0 + c1*x of the rising sides
        fl, fr = np.isfinite(s_left), np.isfinite(s_right)
        c1 = np.r_[-s_left[fl], s_right[fr], np.zeros(n)]
        c0 = np.r_[v[fl] + s_left[fl] * a[fl], v[fr] - s_right[fr] * b[fr], v]
        d1 = c1[:, None] - c1[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = (c0[None, :] - c0[:, None]) / d1
        xi = xi[np.isfinite(xi)]
        cand.append(xi)
        lo, hi = a[0], b[-1]
        kx = np.sort(np.clip(np.concatenate(cand), lo, hi))
        kx = kx[np.r_[True, kx[1:] != kx[:-1]]]   # np.unique's values; its first call imports numpy.ma (50 ms)
        kx = kx[np.r_[True, np.diff(kx) > 1e-6]]  # knots closer than a micrometre are one
        kv = _envelope(kx, a, b, v, s_left, s_right)
        # drop knots in the middle of straight pieces
        keep = np.ones(kx.size, dtype=bool)
        if kx.size > 2:
            s = np.diff(kv) / np.diff(kx)
            keep[1:-1] = ~np.isclose(s[1:], s[:-1], rtol=1e-9, atol=1e-12)
        return cls(kx[keep], kv[keep])


def _merge_equal(a, b, v):
    """Join neighbouring stretches that share a limit."""
    keep = np.r_[True, v[1:] != v[:-1]]
    idx = np.flatnonzero(keep)
    ends = np.r_[idx[1:] - 1, v.size - 1]
    return a[idx], b[ends], v[idx]


def _envelope(x, a, b, v, s_left, s_right):
    """Lower envelope of the stretch cones at positions x (vectorized over x)."""
    x = x[:, None]
    before = np.where(x < a, (a - x) * np.where(np.isfinite(s_left), s_left, 0.0), 0.0)
    after = np.where(x > b, (x - b) * np.where(np.isfinite(s_right), s_right, 0.0), 0.0)
    g = v + before + after
    g = np.where((x < a) & ~np.isfinite(s_left), np.inf, g)
    g = np.where((x > b) & ~np.isfinite(s_right), np.inf, g)
    return g.min(axis=1)


class BlendedProfile:
    """v_d(x, t) moving from one profile to another over ``duration`` [s] from ``t0`` [s].

    v_d = (1 - w) * old(x) + w * new(x) with w = (t - t0)/duration clipped to
    [0, 1].  A convex mix of two functions with slope at most M has slope at
    most M: the ramp rule holds at every instant.  ``time_derivative`` is
    dv_d/dt [m/s^2], for the feedforward that keeps e1' = -e1 while v_d moves.
    """

    def __init__(self, old, new: SpeedProfile, t0: float, duration: float):
        self.old, self.new = old, new
        self.t0, self.duration = float(t0), float(duration)
        self.w = 0.0
        self.held = False

    def at(self, time: float) -> bool:
        """Set the time; True once the blend has reached the new profile."""
        if self.held:
            return False
        self.w = min(max((time - self.t0) / self.duration, 0.0), 1.0)
        return self.w >= 1.0

    def __call__(self, x):
        return (1.0 - self.w) * self.old(x) + self.w * self.new(x)

    def derivative(self, x):
        return (1.0 - self.w) * self.old.derivative(x) + self.w * self.new.derivative(x)

    def time_derivative(self, x):
        if self.held or self.w >= 1.0:
            return np.zeros_like(np.asarray(x, dtype=float))
        return (self.new(x) - self.old(x)) / self.duration

    def frozen(self) -> "BlendedProfile":
        """This blend held at its current w (the start of a newer blend)."""
        f = BlendedProfile(self.old, self.new, self.t0, self.duration)
        f.w, f.held = self.w, True
        return f

    @property
    def lipschitz(self) -> float:
        return max(self.old.lipschitz, self.new.lipschitz)

    @property
    def v_min(self) -> float:
        return min(self.old.v_min, self.new.v_min)


class ProfileStack:
    """Many speed profiles evaluated in one pass: row i on profile ``keys[i]``.

    Each profile's knots are shifted by ``key * stride`` along one axis and padded with a constant piece on
    both sides, so that one ``np.interp`` (and one ``searchsorted`` for v_d') serves every row, whatever
    profile it is on.  A profile's route coordinates must lie within ``stride / 4`` of its knots.
    """

    def __init__(self, stride: float = 1e6):
        self.stride = float(stride)
        self.profiles: list[SpeedProfile] = []
        self._x = self._v = self._slopes = np.empty(0)

    def add(self, profile: SpeedProfile) -> int:
        """Add a profile; its key."""
        self.profiles.append(profile)
        self._stack()
        return len(self.profiles) - 1

    def replace(self, key: int, profile: SpeedProfile) -> None:
        """Profile ``key`` rebuilt (a limit changed)."""
        self.profiles[key] = profile
        self._stack()

    def _stack(self) -> None:
        pad = self.stride / 4
        xs, vs = [], []
        for k, p in enumerate(self.profiles):
            kx, kv = p.knots_x, p.knots_v
            if kx[-1] - kx[0] + 2 * pad >= self.stride:
                raise ProfileError(f"a profile {kx[-1] - kx[0]:.0f} m long does not fit a stack of stride "
                                   f"{self.stride:.0f} m")
            off = k * self.stride
            xs.append(np.concatenate(([kx[0] - pad], kx, [kx[-1] + pad])) + off)
            vs.append(np.concatenate(([kv[0]], kv, [kv[-1]])))
        self._x = np.concatenate(xs) if xs else np.empty(0)
        self._v = np.concatenate(vs) if vs else np.empty(0)
        slopes = np.diff(self._v) / np.diff(self._x) if self._x.size > 1 else np.empty(0)
        self._slopes = np.concatenate(([0.0], slopes, [0.0]))

    def evaluate(self, x, keys) -> tuple[np.ndarray, np.ndarray]:
        """v_d(x) [m/s] and v_d'(x) [1/s] of each row on its own profile."""
        shifted = x + np.asarray(keys) * self.stride
        return np.interp(shifted, self._x, self._v), self._slopes[np.searchsorted(self._x, shifted, side="right")]

    def lipschitz(self, key: int) -> float:
        return self.profiles[key].lipschitz

"""Your own law in place of the paper's: found by name, called like :func:`~.law.switched_feedback`, checked.

``[controller] law = "package.module:function"`` names a function with the signature of
:func:`~sumo_platoon.control.law.switched_feedback`::

    function(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain=..., spacing_gain=...)

arrays in, one entry per platoon member, leader first (``x_ahead``/``y_ahead`` NaN where nothing
is ahead; the gains are arrays too), and the accelerations [m/s^2] and the active branch codes
(:data:`~.law.SPEED`, :data:`~.law.SPACING`) out: a :class:`~.law.Feedback`, or any pair
``(accel, mode)``.  The one :class:`~sumo_platoon.sumo.step.drivers.LawDriver` calls it
where it would call the paper's law; the errors it logs stay the paper's e1 and e2.

The module is looked up on Python's path, then in the scenario's folder, then in the working folder:
a law in a file next to the scenario imports by its file name.
A name that cannot be imported (a module that raises, or calls ``sys.exit()``, while it loads), or
a function that does not take those arguments, is a scenario error (:func:`import_law`).

Each call runs inside one guard, :func:`call_law`.  The law gets read-only copies of the arrays, so
an in-place slip such as ``e1 = y; e1 -= v_d`` fails in the law and cannot change the controller's
state.  Whatever goes wrong becomes one :class:`LawError` naming the law: an exception (``SystemExit``
and ``KeyboardInterrupt`` raised by the law included; a real SIGINT or SIGTERM is passed on), a
result that is not ``(accel, mode)``, arrays of the wrong shape or dtype, a non-finite acceleration,
modes other than 0 and 1.  :class:`LawGuard` then bounds the accelerations by what the vehicle can
do (:func:`~.safety.bound_accel`) and counts the member-steps it clipped.
"""
from __future__ import annotations

import functools
import importlib
import importlib.machinery
import importlib.util
import inspect
import os
import signal
import sys
import traceback

import numpy as np

from .law import SPACING, SPEED
from .safety import VTYPE_ACCEL_LIMIT, bound_accel

#: The arguments a law is called with, in order (the names of :func:`~.law.switched_feedback`).
LAW_ARGUMENTS = ("x", "y", "v_d", "dv_d", "time_headway", "x_ahead", "y_ahead", "speed_gain", "spacing_gain")


class LawError(ValueError):
    """A user's law that cannot be used: not importable, wrong signature, or a bad result.

    ``str(exc)`` is one line naming the law; ``report`` is what ``plugin_error.txt`` holds below that
    line (the law's traceback, or the contract it broke).
    """

    def __init__(self, message: str, report: str | None = None):
        super().__init__(message)
        self.report = report if report is not None else CONTRACT + "\n"


def _import_module(name: str, folders: tuple[str, ...]):
    """Module ``name`` from Python's path, else with its top-level package found in ``folders`` and then the
    working folder (``sys.path`` is left as it is)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        top = name.partition(".")[0]
        if exc.name != top:   # something the module itself imports is missing
            raise
        spec = importlib.machinery.PathFinder.find_spec(top, list(dict.fromkeys((*folders, os.getcwd()))))
        if spec is None:
            raise
    module = importlib.util.module_from_spec(spec)
    sys.modules[top] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(top, None)
        raise
    return importlib.import_module(name)   # a submodule: through the package found


@functools.lru_cache(maxsize=None)
def import_law(spec: str, folders: tuple[str, ...] = ()) -> "UserLaw":
    """The law ``"package.module:function"``, imported once; :class:`LawError` says why it cannot be used.

    ``folders`` (the scenario's folder) and then the working folder are searched after Python's own path.
    """
    module_name, _, function_name = spec.partition(":")
    try:
        module = _import_module(module_name, folders)
    except ModuleNotFoundError as exc:
        where = ", ".join(dict.fromkeys((*folders, os.getcwd())))
        raise LawError(f"cannot import {spec!r}: {type(exc).__name__}: {exc} (looked on Python's path and in "
                       f"{where})") from None
    except (Exception, SystemExit) as exc:   # anything raised while it loads, sys.exit() included
        raise LawError(f"cannot import {spec!r}: {type(exc).__name__}: {exc}") from None
    function = getattr(module, function_name, None)
    if not callable(function):
        raise LawError(f"cannot import {spec!r}: module {module_name!r} has no function {function_name!r}")
    try:
        inspect.signature(function).bind(*LAW_ARGUMENTS[:7], speed_gain=1.0, spacing_gain=1.0)
    except TypeError as exc:
        raise LawError(f"{spec!r} does not take the arguments of switched_feedback "
                       f"({', '.join(LAW_ARGUMENTS)}): {exc}") from None
    except ValueError:   # a builtin without a signature: it is checked when it is called
        pass
    return UserLaw(spec, function)


#: What a law must return, as ``plugin_error.txt`` states it under a broken contract.
CONTRACT = ("A law returns (accel, mode) or a Feedback: accel a float array of shape (n,), finite, in m/s^2; "
            "mode an array of shape (n,) of 0 (speed) and 1 (spacing). Its inputs are read-only.")

#: The arrays a law is called with (every argument but ``time_headway``).
_ARRAYS = tuple(a for a in LAW_ARGUMENTS if a != "time_headway")


class UserLaw:
    """A user's law by name: ``function`` with the signature of switched_feedback; calling it runs :func:`call_law`."""

    def __init__(self, name: str, function):
        self.name = name
        self.function = function

    def __repr__(self) -> str:
        return f"UserLaw({self.name!r})"

    def __call__(self, x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain):
        """Accelerations [m/s^2] and branch codes (int8) for the members, checked (no bound)."""
        return call_law(self, x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain)


def _read_only(a) -> np.ndarray:
    """A copy of ``a`` that the law cannot write into (its own, so the law changes nothing of the controller's)."""
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


def _is_signal(exc: BaseException) -> bool:
    """A KeyboardInterrupt that a real SIGINT or SIGTERM raised (not the law itself): it must stop the run.

    The package's own handlers raise a subclass with ``signum``; Python's default SIGINT handler raises a
    plain one, which may be the user's Ctrl-C.
    """
    if not isinstance(exc, KeyboardInterrupt):
        return False
    return getattr(exc, "signum", None) is not None or signal.getsignal(signal.SIGINT) is signal.default_int_handler


def call_law(law: UserLaw, x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain):
    """The guard: ``law`` on read-only copies of the arrays; its ``(accel, mode)`` checked, or one :class:`LawError`.

    Returns float accelerations [m/s^2] (a new array) and int8 branch codes, one per member.
    """
    n = int(np.shape(x)[0])
    args = dict(zip(_ARRAYS, map(_read_only, (x, y, v_d, dv_d, x_ahead, y_ahead, speed_gain, spacing_gain))))
    try:
        result = law.function(args["x"], args["y"], args["v_d"], args["dv_d"], float(time_headway), args["x_ahead"],
                              args["y_ahead"], speed_gain=args["speed_gain"], spacing_gain=args["spacing_gain"])
        accel, mode = _unpack(law.name, result)
        return _checked(law.name, accel, mode, n)
    except LawError:
        raise
    except BaseException as exc:
        if _is_signal(exc):
            raise
        raise LawError(f"law {law.name} raised {_described(exc)}",
                       "".join(traceback.format_exception(exc))) from exc


def _described(exc: BaseException) -> str:
    """An exception in one line; a write into a read-only input says how to avoid it."""
    text = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
    if isinstance(exc, ValueError) and "read-only" in str(exc):
        text += " (the law's inputs are read-only: copy one before changing it in place, e.g. e1 = y - v_d)"
    return text


def _unpack(name: str, result):
    """``(accel, mode)`` of a Feedback-like result or of a tuple or list whose first two items they are."""
    if hasattr(result, "accel") and hasattr(result, "mode"):
        return result.accel, result.mode
    if isinstance(result, (tuple, list)) and len(result) >= 2:
        return result[0], result[1]
    raise LawError(f"law {name} returned {type(result).__name__}, not (accel, mode) or a Feedback")


def _checked(name: str, accel, mode, n: int):
    accel, mode = np.asarray(accel), np.asarray(mode)
    for what, arr, kinds, expected in (("accelerations", accel, "iuf", "real numbers"),
                                       ("modes", mode, "biuf", "0 (speed) and 1 (spacing)")):
        if arr.dtype.kind not in kinds:
            raise LawError(f"law {name} returned {what} of dtype {arr.dtype}; expected {expected}")
        if arr.shape != (n,):
            raise LawError(f"law {name} returned {what} of shape {arr.shape} for {n} vehicle(s); expected ({n},)")
    with np.errstate(over="ignore", invalid="ignore"):
        accel = accel.astype(float)   # a new array: the controller may change it, the law's stays as it was
    bad = ~np.isfinite(accel)
    if bad.any():
        i = int(np.argmax(bad))
        raise LawError(f"law {name} returned a non-finite acceleration ({accel[i]}) for member {i + 1} of {n}")
    if not np.isin(mode, (SPEED, SPACING)).all():
        raise LawError(f"law {name} returned modes {sorted(set(np.unique(mode).tolist()))}; "
                       f"allowed {SPEED} (speed) and {SPACING} (spacing)")
    return accel, mode.astype(np.int8)


class LawGuard:
    """One controller's user law: :func:`call_law`, then the accelerations bounded by what the vehicle can do.

    The bound is ``[-max_decel, max_accel]`` with each limit the vType's
    (:data:`~.safety.VTYPE_ACCEL_LIMIT`) or the ``[actuator]`` limit where
    that is lower.  Once :meth:`limit_speed` has been given the vehicles'
    maxSpeed [m/s] and the step [s], an acceleration that would take a vehicle
    past that speed within the step is lowered to reach it.  ``clipped``
    counts the member-steps it clipped.
    """

    def __init__(self, law: UserLaw, max_accel: float = np.inf, max_decel: float = np.inf):
        self.law = law
        self.max_accel = min(VTYPE_ACCEL_LIMIT, float(max_accel))
        self.max_decel = min(VTYPE_ACCEL_LIMIT, float(max_decel))
        self.max_speed = np.inf
        self.step_length = 1.0
        self.clipped = 0

    def limit_speed(self, max_speed: float, step_length: float) -> None:
        """Bound the speed too: no command beyond ``max_speed`` [m/s] at the end of a step of ``step_length`` [s].

        Called again (members that join later), the bound is the highest maxSpeed given."""
        given = float(max_speed)
        self.max_speed = given if self.max_speed == np.inf else max(self.max_speed, given)
        self.step_length = float(step_length)

    @classmethod
    def of(cls, options) -> "LawGuard | None":
        """The guard of a :class:`~.options.ControlOptions`' law (None: the paper's law drives)."""
        return None if options.law is None else cls(options.law, options.max_accel, options.max_decel)

    def __call__(self, x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain):
        """Checked and bounded accelerations [m/s^2] and branch codes for the members."""
        accel, mode = call_law(self.law, x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain)
        accel, clipped = bound_accel(accel, self.max_accel, self.max_decel)
        if self.max_speed < np.inf:
            top = (self.max_speed - np.asarray(y, dtype=float)) / self.step_length
            over = accel > top
            if over.any():
                accel = np.where(over, np.maximum(top, -self.max_decel), accel)
                clipped += int(over.sum())
        self.clipped += clipped
        return accel, mode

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
a law in a file next to the scenario imports by its file name.  A name that
cannot be imported, or a function that does not take those arguments, is a scenario error
(:func:`import_law`); a result of the wrong shape or with a non-finite value stops the run
with one line naming the function (:class:`LawError`).
"""
from __future__ import annotations

import functools
import importlib
import importlib.machinery
import importlib.util
import inspect
import os
import sys

import numpy as np

from .law import SPACING, SPEED

#: The arguments a law is called with, in order (the names of :func:`~.law.switched_feedback`).
LAW_ARGUMENTS = ("x", "y", "v_d", "dv_d", "time_headway", "x_ahead", "y_ahead", "speed_gain", "spacing_gain")


class LawError(ValueError):
    """A user's law that cannot be used: not importable, wrong signature, or a bad result."""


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
    except Exception as exc:   # anything the module raises while it loads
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


class UserLaw:
    """A user's law that checks what it returns: ``(accel, mode)`` of shape (n,), finite, modes 0 or 1."""

    def __init__(self, name: str, function):
        self.name = name
        self.function = function

    def __repr__(self) -> str:
        return f"UserLaw({self.name!r})"

    def __call__(self, x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain, spacing_gain):
        """Accelerations [m/s^2] and branch codes (int8) for the members, checked."""
        result = self.function(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead,
                               speed_gain=speed_gain, spacing_gain=spacing_gain)
        accel, mode = self._unpack(result)
        return self._checked(accel, mode, np.shape(x)[0])

    def _unpack(self, result):
        if hasattr(result, "accel") and hasattr(result, "mode"):
            return result.accel, result.mode
        try:
            accel, mode = tuple(result)[:2]
        except (TypeError, ValueError):
            raise LawError(f"law {self.name} returned {type(result).__name__}, not (accel, mode) "
                           "or a Feedback") from None
        return accel, mode

    def _checked(self, accel, mode, n: int):
        try:
            accel = np.asarray(accel, dtype=float)
            mode = np.asarray(mode)
        except (TypeError, ValueError) as exc:
            raise LawError(f"law {self.name} returned values that are not numbers: {exc}") from None
        for what, arr in (("accelerations", accel), ("modes", mode)):
            if arr.shape != (n,):
                raise LawError(f"law {self.name} returned {what} of shape {arr.shape} for {n} vehicle(s); "
                               f"expected ({n},)")
        bad = ~np.isfinite(accel)
        if bad.any():
            i = int(np.argmax(bad))
            raise LawError(f"law {self.name} returned a non-finite acceleration ({accel[i]}) for member {i + 1} "
                           f"of {n}")
        if mode.dtype == bool:
            mode = mode.astype(np.int8)
        if not np.isin(mode, (SPEED, SPACING)).all():
            raise LawError(f"law {self.name} returned modes {sorted(set(np.unique(mode).tolist()))}; "
                           f"allowed {SPEED} (speed) and {SPACING} (spacing)")
        return accel, mode.astype(np.int8, copy=False)

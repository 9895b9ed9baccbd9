"""sumo_platoon: the switched platoon feedback of Arefizadeh, Talebpour and Zelenko
driving platoons through work zones in Eclipse SUMO.

The layers, each depending only on those above it:

- :mod:`sumo_platoon.control`      the law, its options, v_d(x), the target curve, the theorem (pure numpy)
- :mod:`sumo_platoon.scenario`     the scenario schema and its typed, frozen objects
- :mod:`sumo_platoon.analysis`     metrics, comparison metrics, string stability, the steady-state check (pure)
- :mod:`sumo_platoon.io`           run-folder files: atomic writes, trajectories, progress bars
- :mod:`sumo_platoon.sumo`         the kernel (the only module importing libsumo/traci), the stepper, the run
- :mod:`sumo_platoon.experiments`  comparisons of models and parameter sweeps
- :mod:`sumo_platoon.cli`          the ``sumo-platoon`` command

The public API is importable from here and loaded on first use, so that
``import sumo_platoon`` stays cheap:

- :func:`attach_platoon` (returns an :class:`AttachedPlatoon`), :func:`write_platoon_routes`,
  :func:`run_scenario`, :class:`RunHook`, :class:`BranchColours`, :func:`load_scenario`,
  :func:`switched_feedback`, :class:`SpeedProfile`, :class:`Scenario`, :class:`ControlOptions`.
"""
from __future__ import annotations

import importlib

__version__ = "0.3.0"

#: Public name -> the module that defines it.
_API = {
    "attach_platoon": "sumo_platoon.sumo.plugin",
    "write_platoon_routes": "sumo_platoon.sumo.plugin",
    "AttachedPlatoon": "sumo_platoon.sumo.plugin",
    "RunHook": "sumo_platoon.sumo.run.hooks",
    "BranchColours": "sumo_platoon.sumo.run.gui",
    "run_scenario": "sumo_platoon.sumo.run",
    "load_scenario": "sumo_platoon.scenario.loader",
    "Scenario": "sumo_platoon.scenario.model",
    "ScenarioError": "sumo_platoon.scenario.loader",
    "switched_feedback": "sumo_platoon.control.law",
    "SpeedProfile": "sumo_platoon.control.profile",
    "ControlOptions": "sumo_platoon.control.options",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sumo_platoon' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))

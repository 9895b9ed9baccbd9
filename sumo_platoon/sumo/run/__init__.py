"""The co-simulation: a scenario run in SUMO, from the scenario to the run folder.

Three parts, each a module:

- :mod:`.loop`         SUMO's start, the insertion, and the steps: the fleet, the checks, the statistics,
                        the log, SUMO's step, the hooks, the collisions;
- :mod:`.supervision`  the phases, the signals and how the run ended (:class:`Run`, :func:`run_scenario`);
- :mod:`.outputs`      the trajectory log and the checks of SUMO's own files; :mod:`.summary` the figures
                        of ``summary.json``.

Beside them: the run's fleet (:mod:`.fleet`), run hooks (:mod:`.hooks`), sumo-gui (:mod:`.gui`) and the child's side
of a run in a process of its own (:mod:`.child_entry`).
"""
from __future__ import annotations

from .loop import NonFiniteState, PluginError, VehicleLost, non_finite
from .supervision import PHASES, REASONS, Run, run_scenario, run_succeeded

__all__ = ["NonFiniteState", "PHASES", "PluginError", "REASONS", "Run", "VehicleLost", "non_finite", "run_scenario",
           "run_succeeded"]

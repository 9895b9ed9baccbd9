"""The typed scenario: what the loader returns and what flows through the package."""
from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

import numpy as np

from ..control.law import DECAY_LAWS, LINEAR
from ..control.options import LAW_KEYS, ControlOptions, V2VOptions
from ..control.user_law import import_law
from .schema import (ActuatorTable, AutomationTable, ControllerTable, DetectorsTable, NetworkTable, OutputTable,
                     PlatoonTable, ProfileTable, RouteTable, SafetyTable, ScriptedTable, ScriptTable, SensorTable,
                     SimulationTable, SumoTable, TrafficTable, V2VTable)


@dataclass(frozen=True)
class Scenario:
    """A checked scenario: one object per table, defaults filled in, paths absolute.

    ``platoons`` holds every platoon (``[platoon]`` is a scenario with one);
    ``source`` is the scenario file.  Build it with
    :func:`~sumo_platoon.scenario.load_scenario` (a file) or
    :func:`~sumo_platoon.scenario.validate` (a dict in the file's shape).
    """

    simulation: SimulationTable
    network: NetworkTable
    route: RouteTable | None   # None: automated traffic alone, each vehicle on its own route
    platoons: tuple[PlatoonTable, ...]
    profile: ProfileTable
    controller: ControllerTable
    actuator: ActuatorTable
    sensor: SensorTable
    v2v: V2VTable
    traffic: TrafficTable
    output: OutputTable
    detectors: DetectorsTable
    sumo: SumoTable = SumoTable()
    source: str = "<scenario>"
    automation: AutomationTable | None = None   # None: the law drives the scenario's platoons only, no traffic
    safety: SafetyTable = SafetyTable()
    script: ScriptTable | None = None          # None: every platoon leader is driven (by the law or SUMO's model)
    scripted: tuple[ScriptedTable, ...] = ()   # the [[scripted]] vehicles

    @property
    def scripted_ids(self) -> list[str]:
        """The SUMO ids of the ``[[scripted]]`` vehicles, in order."""
        return [v.id or f"scripted.{j + 1}" for j, v in enumerate(self.scripted)]

    @property
    def platoon(self) -> PlatoonTable:
        """The first platoon (the only one of a ``[platoon]`` scenario)."""
        return self.platoons[0]

    @property
    def paper_law(self) -> bool:
        """True when the paper's law drives the platoons (not one of SUMO's models)."""
        return self.controller.model == "paper"

    @property
    def law_name(self) -> str:
        """What drives the platoons: a user's law ``"module:function"``, ``"paper"`` or the SUMO model's name."""
        return self.controller.law or self.controller.model

    @property
    def law_folders(self) -> tuple[str, ...]:
        """Where ``[controller] law`` is also looked for: the scenario's folder (the working folder comes after)."""
        return (str(Path(self.source).resolve().parent),) if self.source != "<scenario>" else ()

    def control_options(self, platoon: PlatoonTable | None = None, law: bool = True,
                        vehicles: int | None = None) -> ControlOptions:
        """The law's settings for one platoon (default the first): ``[controller]``,
        ``[actuator]`` and ``[sensor]`` apply to every platoon, per-vehicle overrides by index.

        ``law=False`` leaves a user's law out (not imported): what reads a run folder needs only its settings.
        ``vehicles`` sizes the per-vehicle settings without a platoon (the automated vehicles in traffic).
        """
        n = vehicles if vehicles is not None else (platoon or self.platoon).vehicles
        c, a, s = self.controller, self.actuator, self.sensor
        per = {name: np.full(n, getattr(c, name), dtype=object) for name in LAW_KEYS}
        if c.spacing_law is None:   # omitted: the paper's linear law in a platoon
            per["spacing_law"][:] = DECAY_LAWS[LINEAR]
        for ov in c.overrides:
            for name in LAW_KEYS:
                value = getattr(ov, name)
                if value is not None:
                    per[name][ov.vehicle - 1] = value

        def code(v):
            return np.array([DECAY_LAWS.index(x) for x in v])

        return ControlOptions(
            code(per["speed_law"]), per["speed_gain"].astype(float), per["speed_scale"].astype(float),
            code(per["spacing_law"]), per["spacing_gain"].astype(float), per["spacing_scale"].astype(float),
            standstill=c.spacing_policy == "standstill", standstill_distance=float(c.standstill_distance),
            step_exact=c.discretization == "step_exact", ballistic=self.simulation.integrator == "ballistic",
            max_accel=_limit(a.max_accel), max_decel=_limit(a.max_decel), lag=float(a.lag),
            gap_noise=float(s.gap_noise), speed_noise=float(s.speed_noise), delay=float(s.delay),
            seed=int(s.seed), compensation=s.compensation == "predictor", jerk_psd=float(s.jerk_psd),
            model_accel_psd=float(s.model_accel_psd), v2v=self._v2v(),
            law=import_law(c.law, self.law_folders) if c.law and law else None)

    def _v2v(self) -> V2VOptions | None:
        v = self.v2v
        if not v.enabled:
            return None
        return V2VOptions(float(v.rate), float(v.latency), float(v.loss_rate), float(v.burst_length), int(v.seed))

    def to_dict(self) -> dict:
        """The resolved scenario as plain data (``scenario.json`` in a run folder)."""
        out = {f.name: plain(getattr(self, f.name)) for f in fields(self)
               if f.name not in ("platoons", "source")}
        if self.platoons:
            out["platoon"] = plain(self.platoon)
        out["platoons"] = [plain(p) for p in self.platoons]
        out["_source"] = self.source
        return out


def plain(obj):
    """Dataclasses and tuples as dicts and lists (JSON-ready)."""
    if is_dataclass(obj):
        return {f.name: plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [plain(v) for v in obj]
    return obj


def _limit(v) -> float:
    return np.inf if v is None else float(v)

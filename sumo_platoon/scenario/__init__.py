"""The scenario layer: the schema of scenario files, and loading them into typed, frozen objects.

- :mod:`.schema`  one dataclass per TOML table, each key with its type, default, check, unit and meaning
- :mod:`.model`   :class:`Scenario`, what the loader returns and what flows through the package
- :mod:`.loader`  reading and checking files (every problem at once), ``--set`` overrides, paths
- :mod:`.sumocfg` SUMO configurations (``.sumocfg``) read as SUMO reads them; the SUMO options a run owns
"""
from .loader import (SUMO_PREFIX, ScenarioError, apply_override, check_table, load_scenario, parse_assignments,
                     parse_value, read_toml, resolve_file, scenario_from_dict, validate)
from .model import Scenario
from .schema import (MODELS, REQUIRED, TABLES, ActuatorTable, ControllerTable, DetectorsTable, DetectorTable, Key,
                     LawOverrideTable, NetworkTable, OutputTable, PerturbationTable, PlatoonTable, ProfileTable,
                     RouteTable, SensorTable, SimulationTable, TrafficTable, V2VTable, default, keys_of)

__all__ = [
    "SUMO_PREFIX", "ScenarioError", "apply_override", "check_table", "load_scenario", "parse_assignments",
    "parse_value", "read_toml", "resolve_file", "scenario_from_dict", "validate", "Scenario", "MODELS",
    "REQUIRED", "TABLES", "ActuatorTable", "ControllerTable", "DetectorsTable", "DetectorTable", "Key",
    "LawOverrideTable", "NetworkTable", "OutputTable", "PerturbationTable", "PlatoonTable", "ProfileTable",
    "RouteTable", "SensorTable", "SimulationTable", "TrafficTable", "V2VTable", "default", "keys_of",
]

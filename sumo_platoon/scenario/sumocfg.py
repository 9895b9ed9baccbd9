"""SUMO's own configuration files (``.sumocfg``) and the SUMO options a scenario may pass, without SUMO.

A ``.sumocfg`` holds one element per option inside section elements (``<input>``, ``<time>``,
``<processing>``...), its value in a ``value`` (or ``v``) attribute or as the element's text.
SUMO reads a relative file name in it against the folder of the configuration file
(``FileHelpers::checkForRelativity``), splits file lists at commas, trims each name, decodes
``%xx`` escapes and keeps ``stdout``, ``stderr`` and ``nul`` as they are; :func:`read_sumocfg`
does the same, so a scenario can take the network, the traffic and the time frame of a config
before SUMO starts.  ``tests/test_sumocfg.py`` checks the result against the paths SUMO itself
writes with ``--save-configuration``.

:data:`RUN_OWNED` lists the options a run sets itself; ``[sumo] options`` may not set them
(:func:`check_sumo_options`), and a config's values for them are overridden on SUMO's
command line.
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

#: Other names SUMO accepts for an option in a configuration or on the command line.
SYNONYMS = {
    "n": "net-file", "net": "net-file", "r": "route-files", "routes": "route-files",
    "a": "additional-files", "additional": "additional-files", "c": "configuration-file",
    "configuration": "configuration-file", "b": "begin", "e": "end", "l": "log", "log-file": "log",
    "g": "gui-settings-file", "Q": "quit-on-end", "S": "start", "d": "delay", "D": "demo",
}

#: Options of SUMO's ``<input>`` section that name files, and the scenario key each one fills.
FILE_OPTIONS = {"net-file": "network.net", "route-files": "traffic.routes", "additional-files": "traffic.additional"}

#: Options a run sets itself: option -> what to use instead.  A config's values for them are
#: overridden on SUMO's command line; ``[sumo] options`` may not name them.
RUN_OWNED = {
    "configuration-file": "[network] sumocfg", "net-file": "[network] net (or the .sumocfg's net-file)",
    "route-files": "[traffic] routes (the run adds the platoon's route file)",
    "additional-files": "[traffic] additional", "begin": "[simulation] begin", "end": "[simulation] end",
    "step-length": "[simulation] step_length", "seed": "[simulation] seed", "random": "[simulation] seed",
    "step-method.ballistic": "[simulation] integrator",
    "collision.action": "[simulation] on_collision (the run reports every contact, nobody is removed)",
    "collision.mingap-factor": "[simulation] on_collision", "collision.check-junctions": "[simulation] on_collision",
    "collision-output": "the run's collisions.xml", "tripinfo-output": "the run's tripinfo.xml",
    "log": "the run's sumo.log", "no-step-log": "the run's progress bar",
    "time-to-teleport": "nothing: a platoon vehicle must never be teleported",
    "remote-port": "the run's own connection", "num-clients": "the run's own connection",
    "precision": "[detectors] (the run writes detector times to 6 decimals)",
    "fcd-output": "[output] fcd", "device.fcd.explicit": "[output] fcd",
    "device.emissions.probability": "sumo-platoon compare (it turns the emission device on)",
    "tripinfo-output.write-unfinished": "sumo-platoon compare",
    "start": "sumo-platoon run --gui", "quit-on-end": "sumo-platoon run --gui-keep",
    "delay": "sumo-platoon run --delay", "gui-settings-file": "sumo-platoon run --gui-settings",
    "demo": "nothing: a run ends once",
    "scale": "scaled route files of the background traffic (SUMO's --scale would copy the platoon's vehicles too)",
    "mesosim": "nothing: the platoon needs SUMO's microscopic model",
}

def _is_one(text: str) -> bool:
    try:
        return float(text) == 1.0
    except ValueError:
        return False


#: Options a config may set only to their defaults (other values would break the platoon, and overriding
#: them would change the config's own traffic): option -> (whether a value is fine, why not).
CONFIG_REFUSED = {
    "scale": (_is_one, "SUMO's --scale copies every vehicle, the platoon's too; scale the background's route files"),
    "mesosim": (lambda v: not _true(v), "the platoon needs SUMO's microscopic model"),
}

#: The special file names SUMO does not resolve against the configuration's folder.
_SPECIAL_FILES = {"stdout": "stdout", "STDOUT": "stdout", "-": "stdout", "stderr": "stderr", "STDERR": "stderr",
                  "nul": "/dev/null", "NUL": "/dev/null"}


class SumoConfigError(ValueError):
    """A ``.sumocfg`` that cannot be read."""


def option_name(name: str) -> str:
    """SUMO's long name of an option given by any of its names (``n``, ``net``, ``net-file``...)."""
    return SYNONYMS.get(name, name)


def resolve_config_file(name: str, config: Path) -> str:
    """One file name of a config as SUMO resolves it: against the config's folder, ``%xx`` decoded."""
    name = name.strip()
    if name in _SPECIAL_FILES:
        return _SPECIAL_FILES[name]
    path = Path(unquote(name))
    return str(path if path.is_absolute() else (config.parent / path).resolve())


def substitute_environment(value: str) -> str:
    """``${NAME}`` replaced by the environment variable NAME, as SUMO does when it loads a config."""
    return _ENV_VAR.sub(lambda m: os.environ.get(m.group(1), m.group(0)), value)


_ENV_VAR = re.compile(r"\$\{(\w+)\}")


def parse_sumo_time(text: str) -> float:
    """A SUMO time value in seconds: ``"300"``, ``"2.5"``, ``"15:0:0"`` (h:m:s) or ``"1:2:0:0"`` (d:h:m:s)."""
    parts = [float(p) for p in text.strip().split(":")]
    if len(parts) > 4:
        raise ValueError(f"not a SUMO time: {text!r}")
    seconds = 0.0
    for unit, value in zip((86400.0, 3600.0, 60.0, 1.0)[4 - len(parts):], parts):
        seconds += unit * value
    return seconds


def _true(text: str) -> bool:
    return text.strip().lower() in ("true", "1", "yes", "on", "x")


@dataclass(frozen=True)
class SumoConfig:
    """The options of one ``.sumocfg``, by SUMO's long option names, values as written."""

    path: Path
    options: dict = field(default_factory=dict)

    def files(self, option: str) -> tuple[str, ...]:
        """The files of a file option, resolved as SUMO resolves them (empty if the config has none)."""
        value = self.options.get(option, "")
        return tuple(resolve_config_file(f, self.path) for f in value.split(",") if f.strip())

    def time(self, option: str) -> float | None:
        """A time option (``begin``, ``end``, ``step-length``) in seconds, or None."""
        value = self.options.get(option)
        if value is None:
            return None
        try:
            return parse_sumo_time(value)
        except ValueError:
            raise SumoConfigError(f"{self.path}: <{option} value={value!r}>: not a SUMO time") from None

    def refused(self) -> list[str]:
        """What this config sets that a platoon run cannot take (:data:`CONFIG_REFUSED`), one line each."""
        out = []
        for option, (fine, why) in CONFIG_REFUSED.items():
            value = self.options.get(option)
            if value is not None and not fine(value):
                out.append(f"{self.path}: <{option} value={value!r}/>: {why}")
        return out

    def scenario_values(self) -> dict:
        """The scenario keys (dotted) this config gives values for: its files, time frame, seed and update."""
        out: dict = {}
        for option, dotted in FILE_OPTIONS.items():
            files = self.files(option)
            if files:
                out[dotted] = files[0] if option == "net-file" else list(files)
        for option, dotted in (("begin", "simulation.begin"), ("end", "simulation.end"),
                               ("step-length", "simulation.step_length")):
            t = self.time(option)
            if t is not None and not (option == "end" and t < 0):   # SUMO's end -1: no end
                out[dotted] = t
        if "seed" in self.options:
            try:
                out["simulation.seed"] = int(self.options["seed"])
            except ValueError:
                raise SumoConfigError(f"{self.path}: <seed value={self.options['seed']!r}>: not an integer") \
                    from None
        if "step-method.ballistic" in self.options:
            out["simulation.integrator"] = "ballistic" if _true(self.options["step-method.ballistic"]) else "euler"
        return out


def read_sumocfg(path: str | Path) -> SumoConfig:
    """Read a ``.sumocfg``; :class:`SumoConfigError` names the file and what is wrong."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise SumoConfigError(f"{path}: SUMO configuration file not found") from None
    except (ET.ParseError, OSError) as exc:
        raise SumoConfigError(f"{path}: not a readable SUMO configuration ({exc})") from None
    if root.tag not in ("configuration", "sumoConfiguration"):
        raise SumoConfigError(f"{path}: not a SUMO configuration (its root element is <{root.tag}>)")
    options = {}
    for section in root:
        for el in section:
            if not isinstance(el.tag, str):   # comments
                continue
            value = el.get("value", el.get("v", (el.text or "").strip()))
            if value:
                options[option_name(el.tag)] = substitute_environment(value)
    return SumoConfig(path.resolve(), options)


# --- [sumo] options ------------------------------------------------------------------------------
_OPTION = re.compile(r"^--?([A-Za-z][A-Za-z0-9_.\-]*)(=.*)?$")


def option_names(args) -> list[str]:
    """The long names of the options in a SUMO argument list (``--threads 2``, ``--threads=2``, ``-b 0``)."""
    names = []
    for a in args:
        m = _OPTION.match(a)
        if m:
            names.append(option_name(m.group(1)))
    return names


def check_sumo_options(args) -> str | None:
    """Why an ``[sumo] options`` list is refused (None: fine): not strings, or options the run owns."""
    if not all(isinstance(a, str) and a for a in args):
        return "must be a list of SUMO command-line arguments (strings), e.g. [\"--threads\", \"2\"]"
    if args and not _OPTION.match(args[0]):
        return f"must start with an option (--name), not {args[0]!r}"
    owned = [n for n in option_names(args) if n in RUN_OWNED]
    if owned:
        return "; ".join(f"--{n} is set by the run (use {RUN_OWNED[n]})" for n in dict.fromkeys(owned))
    return None


check_sumo_options.rule = "options (--name value ...), not those the run sets itself"

"""A scenario as TOML text: what the loader reads back to the same values, float for float.

:func:`scenario_toml` writes a scenario in the file's shape (a dict of tables, as
:func:`~sumo_platoon.scenario.loader.read_toml` returns it): tables of scalars and lists, lists of tables
inside a table as inline tables (``perturbations = [{ vehicle = 3, dx = 10.0 }]``), and a list of tables at
the top (``[[platoons]]``, ``[[scripted]]``) as an array of tables.  Floats are written by ``repr``, the
shortest text that reads back to the same float, so a run of the written file starts from the same numbers.
"""
from __future__ import annotations

import math


def toml_value(v) -> str:
    """One TOML value: a boolean, integer, float (exact), string, list, or an inline table."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items() if x is not None) + " }"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _key(name: str) -> str:
    return name if name and all(c.isalnum() or c in "_-" for c in name) else toml_value(str(name))


def scenario_toml(raw: dict, header: str = "") -> str:
    """The TOML text of a scenario dict; ``header`` lines go first as comments.  None values are left out (a
    key left out is its default)."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    for name, value in raw.items():
        if isinstance(value, dict):
            lines += ["", f"[{_key(name)}]"]
            lines += [f"{_key(k)} = {toml_value(v)}" for k, v in value.items() if v is not None]
        elif isinstance(value, list) and value and all(isinstance(t, dict) for t in value):
            for table in value:
                lines += ["", f"[[{_key(name)}]]"]
                lines += [f"{_key(k)} = {toml_value(v)}" for k, v in table.items() if v is not None]
        elif value is not None and not isinstance(value, list):
            raise ValueError(f"top-level {name!r} = {value!r}: a scenario holds tables only")
    return "\n".join(lines).lstrip("\n") + "\n"

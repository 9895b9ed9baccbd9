"""Shared fixtures: a short real SUMO work zone and scenario writers."""
from __future__ import annotations

import os
import shutil
import tempfile
import tomllib
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"
SHORT = DATA / "short.toml"

#: The suite's own network cache (sumo_platoon.sumo.prepare.network.network_cache): one folder for the whole
#: session, its processes and pytest-xdist's workers (they inherit the environment), removed at its end; never the
#: user's.  A test of netconvert itself sets SUMO_PLATOON_CACHE=off.
_CACHE_OWNER = "SUMO_PLATOON_TEST_CACHE_OWNER"


def pytest_configure(config):
    if "SUMO_PLATOON_CACHE" not in os.environ:
        os.environ["SUMO_PLATOON_CACHE"] = tempfile.mkdtemp(prefix="sumo-platoon-test-networks-")
        os.environ[_CACHE_OWNER] = str(os.getpid())


def pytest_unconfigure(config):
    if os.environ.get(_CACHE_OWNER) == str(os.getpid()):
        shutil.rmtree(os.environ["SUMO_PLATOON_CACHE"], ignore_errors=True)


def scenario_dict(base: Path = SHORT) -> dict:
    """The base scenario as a dict, with network paths made absolute."""
    raw = tomllib.loads(base.read_text())
    for key in ("net", "nodes", "edges"):
        if key in raw.get("network", {}):
            raw["network"][key] = str((base.parent / raw["network"][key]).resolve())
    return raw


def dump_toml(data: dict) -> str:
    """A small TOML writer for test scenarios (tables of scalars, lists, inline tables)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = []
    for table, keys in data.items():
        if isinstance(keys, dict):
            lines.append(f"[{table}]")
            lines += [f"{k} = {value(v)}" for k, v in keys.items()]
            lines.append("")
    return "\n".join(lines)


def apply_changes(data: dict, changes: dict | None) -> dict:
    """Update scenario tables in place: nested dicts update a table, ``None`` deletes a table or key."""
    for table, keys in (changes or {}).items():
        if keys is None:
            data.pop(table, None)
        elif not isinstance(keys, dict):
            data[table] = keys
        else:
            tab = data.setdefault(table, {})
            for k, v in keys.items():
                if v is None:
                    tab.pop(k, None)
                else:
                    tab[k] = v
    return data


@pytest.fixture
def write_scenario(tmp_path):
    """Write a variant of the short scenario: ``write_scenario({"platoon": {"vehicles": 3}})``.

    Nested dicts update the base tables; a value of ``None`` deletes the key.
    """
    def write(changes: dict | None = None, name: str = "scenario.toml", base: Path = SHORT) -> Path:
        data = apply_changes(scenario_dict(base), changes)
        path = tmp_path / name
        path.write_text(dump_toml(data), encoding="utf-8")
        return path

    return write

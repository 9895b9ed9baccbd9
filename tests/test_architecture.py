"""The package's shape: layers that depend one way, no import cycle, pure layers free of SUMO, short functions."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sumo_platoon"

#: What each layer may import from the package (besides itself and the root's __version__).
ALLOWED = {
    "control": set(),
    "scenario": {"control"},
    "analysis": {"control"},
    "io": set(),
    "report": {"control", "analysis", "io"},
    "sumo": {"control", "scenario", "analysis", "io"},
    "experiments": {"control", "scenario", "analysis", "io", "sumo"},
    "cli": {"control", "scenario", "analysis", "io", "report", "sumo", "experiments"},
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every package module a file imports, at the top or inside functions."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("sumo_platoon")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("sumo_platoon"):
                continue
            for a in node.names:   # "from . import x" may name a module
                sub = f"{target}.{a.name}"
                out.add(sub if (ROOT / Path(*sub.split("."))).with_suffix(".py").is_file()
                        or (ROOT / Path(*sub.split("."))).is_dir() else target)
    return out


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports_of(p) - {module_name(p)} for p in PACKAGE.rglob("*.py")}


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_no_import_cycle_inside_the_package():
    g = graph()
    # a module imports its own package's __init__ when it uses a relative import: that edge is not a cycle
    edges = {m: {t for t in ts if t in g and not m.startswith(t + ".")} for m, ts in g.items()}
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_layers_depend_one_way():
    wrong = []
    for module, targets in graph().items():
        mine = layer(module)
        if mine not in ALLOWED:
            continue
        for t in targets:
            other = layer(t)
            if other and other != mine and other not in ALLOWED[mine]:
                wrong.append(f"{module} imports {t}")
    assert not wrong, wrong


#: The rooms of ``sumo_platoon.sumo``, lowest first: each imports only the rooms before it.
SUMO_ROOMS = ("kernel", "process", "route", "prepare", "step", "readouts", "run", "plugin")


def test_the_rooms_of_sumo_are_layers():
    """No import runs back up: prepare never imports step, readouts never run, process never run."""
    def room(module):
        parts = module.split(".")
        return parts[2] if len(parts) > 2 and parts[1] == "sumo" else None

    rooms = {room(module_name(p)) for p in (PACKAGE / "sumo").rglob("*.py")} - {None, "__init__"}
    assert rooms == set(SUMO_ROOMS), f"a room of sumo/ is not in SUMO_ROOMS: {sorted(rooms - set(SUMO_ROOMS))}"
    wrong = []
    for module, targets in graph().items():
        mine = room(module)
        if mine is None:
            continue
        for t in targets:
            other = room(t)
            if other is not None and other != mine and SUMO_ROOMS.index(other) > SUMO_ROOMS.index(mine):
                wrong.append(f"{module} imports {t}")
    assert not wrong, wrong


def test_only_the_kernel_imports_libsumo_or_traci():
    found = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n.split(".")[0] in ("libsumo", "traci") for n in names):
                found.append(module_name(path))
    assert set(found) == {"sumo_platoon.sumo.kernel"}, found


@pytest.mark.parametrize("modules", [["sumo_platoon.control"], ["sumo_platoon.analysis.metrics",
                                     "sumo_platoon.analysis.comparison", "sumo_platoon.analysis.string_stability",
                                     "sumo_platoon.analysis.validation", "sumo_platoon.analysis.theorem",
                                      "sumo_platoon.analysis.passage", "sumo_platoon.analysis.verdicts"],
                                     ["sumo_platoon.scenario"], ["sumo_platoon"],
                                     ["sumo_platoon.report.page", "sumo_platoon.report.plot"]])
def test_pure_layers_load_no_sumo_module(modules):
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "bad = [m for m in ('libsumo', 'traci', 'sumolib', 'sumo') if m in sys.modules]\n"
            "print(bad)\nsys.exit(1 if bad else 0)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, f"{modules} loaded {proc.stdout.strip()} {proc.stderr}"


def test_no_function_over_80_lines():
    long = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 80:
                long.append(f"{module_name(path)}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not long, long


def test_the_schema_and_sumo_name_the_same_models():
    from sumo_platoon.scenario.schema import MODELS
    from sumo_platoon.sumo.prepare.models import ALL_MODELS, SUMO_MODELS

    assert list(MODELS) == ALL_MODELS == ["paper", *SUMO_MODELS]


def test_the_public_api_is_importable_from_the_top():
    import sumo_platoon

    for name in ("attach_platoon", "switched_feedback", "SpeedProfile", "load_scenario", "run_scenario",
                 "Scenario", "ControlOptions"):
        assert callable(getattr(sumo_platoon, name)), name
    assert sumo_platoon.switched_feedback is __import__("sumo_platoon.control.law", fromlist=["x"]).switched_feedback


def _parameters(node) -> int:
    a = node.args
    n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
    first = (a.posonlyargs + a.args)[:1]
    return n - (1 if first and first[0].arg in ("self", "cls") else 0)


#: Classes still over 200 lines, each with the work that grew it: drop one from here once it is split.
PENDING_CLASSES: dict[str, str] = {}


def test_no_class_over_200_lines_and_no_signature_over_12_parameters():
    big, wide = [], []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno >= 200 \
                    and f"{module_name(path)}.{node.name}" not in PENDING_CLASSES:
                big.append(f"{module_name(path)}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _parameters(node) > 12:
                wide.append(f"{module_name(path)}.{node.name}: {_parameters(node)} parameters")
    assert not big and not wide, big + wide


#: A private attribute of another library the kernel needs: libsumo's compiled entry points (the hot path's
#: per-vehicle calls without their Python wrappers; there is no public way to them).
FOREIGN_PRIVATE = {"_libsumo"}


def test_no_reach_into_another_objects_private_attribute():
    """``x._name`` only on ``self`` or ``cls`` (a named tuple's ``_replace`` is public)."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            name = None
            if isinstance(node, ast.Attribute) and not (isinstance(node.value, ast.Name)
                                                         and node.value.id in ("self", "cls", "os")):
                name = node.attr
            elif isinstance(node, ast.Call) and getattr(node.func, "id", "") == "getattr" and len(node.args) > 1 \
                    and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str):
                name = node.args[1].value
            if name and name.startswith("_") and not name.startswith("__") \
                    and name not in {"_replace", "_asdict", "_fields", "_fill_text"} | FOREIGN_PRIVATE:
                found.append(f"{module_name(path)}:{node.lineno} {name}")
    assert not found, found

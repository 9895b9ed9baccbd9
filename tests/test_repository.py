"""The repository's shape around the package: tools/ holds tools, studies/ the studies, tests/ the test helpers."""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted(p for p in (ROOT / "studies").glob("*.py") if not p.name.startswith("_"))
#: Files that still patch sys.path, each with who changes it: drop a file from here once it is done.
PENDING: dict[str, str] = {}


def python_files(*folders: str) -> list[Path]:
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


def patches_sys_path(path: Path) -> bool:
    """Whether a file changes ``sys.path`` (``sys.path.insert/append/extend``, an assignment to it)."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        target = node.func.value if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) else None
        targets = node.targets if isinstance(node, ast.Assign) else [target] if target is not None else []
        for t in targets:
            if isinstance(t, ast.Attribute) and t.attr == "path" and isinstance(t.value, ast.Name) \
                    and t.value.id == "sys":
                return True
    return False


def test_no_script_patches_sys_path():
    # the package is installed (pip install -e .): tools, studies and tests import it as users do
    files = python_files("tools", "studies", "tests", "sumo_platoon")
    assert len(files) > 60
    found = [str(p.relative_to(ROOT)) for p in files if patches_sys_path(p)]
    assert set(found) <= set(PENDING), f"these patch sys.path: {sorted(set(found) - set(PENDING))}"


def test_the_check_sees_a_patch(tmp_path):
    for line in ("sys.path.insert(0, 'x')", "sys.path.append('x')", "sys.path = ['x']"):
        (tmp_path / "x.py").write_text(f"import sys\n{line}\n")
        assert patches_sys_path(tmp_path / "x.py"), line
    (tmp_path / "x.py").write_text("import os\nos.path.join('a', 'b')\n")
    assert not patches_sys_path(tmp_path / "x.py")


def test_no_study_or_tool_imports_the_tests():
    test_modules = {p.stem for p in (ROOT / "tests").glob("*.py")}
    wrong = []
    for path in python_files("studies", "tools"):
        if str(path.relative_to(ROOT)) in PENDING:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            wrong += [f"{path.relative_to(ROOT)} imports {n}" for n in names
                      if n.split(".")[0] in test_modules | {"tests"}]
    assert not wrong, wrong


def test_every_study_runs_as_documented():
    # python studies/NAME.py from any folder: here its --help, all at once
    procs = {p.name: subprocess.Popen([sys.executable, str(p), "--help"], cwd=ROOT / "docs", text=True,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE) for p in STUDIES}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0 and "usage:" in out, f"{name}: {err[-2000:]}"
    readme = (ROOT / "studies" / "README.md").read_text(encoding="utf-8")
    assert "python studies/NAME.py" in readme
    for p in STUDIES:
        assert f"`{p.name}`" in readme, f"studies/README.md does not list {p.name}"


def test_the_docs_name_only_files_that_are_there():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *(ROOT / "studies").glob("*.md")]
    named = re.compile(r"(?<![\w:/.-])((?:tools|studies|tests)/[\w/]+\.(?:py|md))")
    missing = [f"{page.relative_to(ROOT)}: {m}" for page in pages
               for m in named.findall(page.read_text(encoding="utf-8"))
               if not (ROOT / m).is_file() and not Path(m).stem.isupper()]   # studies/NAME.py: a placeholder
    assert not missing, missing

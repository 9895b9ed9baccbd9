"""tools/code_size.py: the code's size figures from git, without a checkout (no SUMO)."""
from __future__ import annotations

import importlib
import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "code_size.py"


def in_git() -> bool:
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True).returncode == 0


pytestmark = pytest.mark.skipif(not in_git(), reason="needs the git repository")


def resolve(qualified: str):
    """The object a qualified name such as ``sumo.step.fleet.Fleet.step`` names (None if it does not exist)."""
    parts = f"sumo_platoon.{qualified}".split(".")
    for k in range(len(parts), 1, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for name in parts[k:]:
            obj = getattr(obj, name, None)
            if obj is None:
                return None
        return obj
    return None


def test_the_table_of_head_names_a_function_that_exists(tmp_path):
    out = tmp_path / "code-size.md"
    proc = subprocess.run([sys.executable, str(TOOL), "HEAD", "--markdown", str(out)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text(encoding="utf-8")
    assert text == proc.stdout
    row = next(line for line in text.splitlines() if line.startswith("| longest function |"))
    name, path, lines = re.search(r"`([\w.]+)` \(([\w/]+\.py)\): (\d+) lines", row).groups()
    function = resolve(name)
    assert callable(function), f"{name} (from {row}) is not a function of the package"
    assert Path(inspect.getsourcefile(function)).resolve() == (ROOT / "sumo_platoon" / path).resolve()
    committed = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", "sumo_platoon"], cwd=ROOT).returncode == 0
    if committed:   # the work tree is HEAD: the length is the one Python sees
        source, _ = inspect.getsourcelines(function)
        decorators = sum(1 for line in source if line.lstrip().startswith("@"))
        assert len(source) - decorators == int(lines)
    for figure in ("largest class", "widest signature"):
        row = next(line for line in text.splitlines() if line.startswith(f"| {figure} |"))
        assert resolve(re.search(r"`([\w.]+)`", row).group(1)) is not None, row


def test_a_revision_git_does_not_know_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, str(TOOL), "no-such-revision"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1 and "no-such-revision" in proc.stderr

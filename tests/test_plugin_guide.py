"""Every code block of docs/plugin-guide.md, run in order in one folder: the guide cannot drift from the code."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "plugin-guide.md"
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```\s*$", re.M | re.S)


def code_blocks(markdown: str) -> list[tuple[str, str, str]]:
    """(language, title, code) of every fenced block, in order."""
    out = []
    for lang, info, code in FENCE.findall(markdown):
        title = re.search(r'title="([^"]+)"', info)
        out.append((lang, title.group(1) if title else "", code))
    return out


def test_the_guide_has_the_blocks_the_test_knows_how_to_run():
    blocks = code_blocks(GUIDE.read_text(encoding="utf-8"))
    assert [b[0] for b in blocks] == ["python", "python", "python", "toml", "sh"]
    assert all(title for lang, title, _ in blocks if lang == "toml")   # a file the later blocks use


@pytest.mark.slow
def test_every_block_of_the_plugin_guide_runs(tmp_path):
    shutil.copytree(ROOT / "scenarios" / "networks", tmp_path / "scenarios" / "networks")
    env = dict(os.environ, PYTHONPATH=str(ROOT), PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("DISPLAY", None)
    outputs = []
    for k, (lang, title, code) in enumerate(code_blocks(GUIDE.read_text(encoding="utf-8"))):
        if lang == "toml":
            (tmp_path / title).write_text(code, encoding="utf-8")
            continue
        cmd = [sys.executable, "-c", code] if lang == "python" else ["bash", "-euo", "pipefail", "-c", code]
        proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"block {k + 1} ({lang}) failed:\n{code}\n{proc.stderr[-3000:]}"
        outputs.append(proc.stdout)
    first, second, third = outputs[:3]
    assert "10 members arrived, lost: []" in first
    low, high = map(float, re.search(r"headway ([\d.]+) \.\. ([\d.]+) s", first).groups())
    assert 0.98 < low and high < 1.02
    assert "steps until the last member arrived" in second
    assert "branches used: [0, 1]" in third
    assert (tmp_path / "runs" / "acc" / "summary.json").is_file()
    md = (tmp_path / "runs" / "acc_vs" / "comparison.md").read_text()
    for row in ("| paper |", "| idm |", "| sumo_platoon.control.laws:linear_acc |"):
        assert row in md

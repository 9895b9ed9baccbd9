"""The figures tool draws the paper's two plots from a real run folder."""
import subprocess
import sys
from pathlib import Path

import pytest

from sumo_platoon.cli import main

from conftest import SHORT

ROOT = Path(__file__).parents[1]


@pytest.mark.slow
def test_paper_figures_from_a_run(tmp_path):
    pytest.importorskip("matplotlib")
    assert main(["run", str(SHORT), "--out", str(tmp_path), "--no-progress", "--end", "30"]) == 0
    proc = subprocess.run([sys.executable, str(ROOT / "tools/figures.py"), str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name in ("speed_vs_location.png", "headway_vs_distance.png"):
        png = tmp_path / name
        assert png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_figures_refuse_a_folder_without_a_run(tmp_path):
    pytest.importorskip("matplotlib")
    proc = subprocess.run([sys.executable, str(ROOT / "tools/figures.py"), str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "not a sumo-platoon run folder" in proc.stderr + proc.stdout

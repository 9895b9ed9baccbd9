"""sumo-gui: a missing display reported at once, the branch colours, and a real screenshot under Xvfb."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import SHORT
from sumo_platoon.control.law import CAPPED, LEADER, MODE_NAMES, SPACING, SPEED, Feedback
from sumo_platoon.sumo.run.gui import BRANCH_COLOURS, GuiOptions, display_codes, display_problem

ROOT = Path(__file__).resolve().parents[1]


def test_no_display_is_reported_at_once_with_exit_2(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)}
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "sumo_platoon", "run", str(SHORT), "--out", str(tmp_path / "o"),
                           "--gui"], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert time.monotonic() - t0 < 20      # not traci's minute of retries
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "DISPLAY is not set" in lines[0] and "xvfb-run" in lines[0]
    assert not (tmp_path / "o").exists()


def test_display_problems():
    assert "DISPLAY is not set" in display_problem({})
    assert "no X server listens on /tmp/.X11-unix/X987" in display_problem({"DISPLAY": ":987"})
    assert "not an X display name" in display_problem({"DISPLAY": "screen"})


def test_gui_options_become_sumo_gui_options(tmp_path):
    settings = tmp_path / "view.xml"
    opts = GuiOptions(delay_ms=40, settings=str(settings), keep=True)
    assert opts.arguments() == ["--start", "true", "--quit-on-end", "false", "--delay", "40.0",
                                "--gui-settings-file", str(settings)]
    assert GuiOptions().arguments() == ["--start", "true", "--quit-on-end", "true"]


def test_display_codes_name_the_branch_the_leader_and_a_cap():
    class State:
        feedback = Feedback(np.zeros(4), np.array([SPEED, SPACING, SPEED, SPACING], dtype=np.int8), np.zeros(4),
                            np.array([np.nan, 0.1, -0.3, 2.0]))
        capped = np.array([False, False, False, True])

    assert display_codes(State()).tolist() == [LEADER, SPACING, SPEED, CAPPED]
    assert len({c[:3] for c in BRANCH_COLOURS.values()}) == len(BRANCH_COLOURS)   # five distinct colours


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (Debian: apt-get install xvfb)")
def test_sumo_gui_shows_the_platoon_coloured_by_branch(tmp_path):
    """sumo-gui under Xvfb on the short work zone (tools/gui_screenshot.py, as the docs' pictures are made); the
    screenshot of its last step shows the colours."""
    pytest.importorskip("PIL.ImageGrab")
    png, run = tmp_path / "shot.png", tmp_path / "run"
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "gui_screenshot.py"), str(SHORT), str(png),
                           "--center", "1003", "0", "--zoom", "1500", "--end", "20", "--run-dir", str(run),
                           "--delay", "5", "--timeout", "240"], capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((run / "summary.json").read_text())
    command = (run / "sumo_command.txt").read_text()
    assert summary["status"] == "completed" and summary["collisions"] == 0
    assert "sumo-gui" in command and "--delay 5.0" in command and "--quit-on-end false" in command
    counts = colour_counts(png)
    # ten cars of about 15 x 6 px at this zoom: the leader green, the followers blue and orange
    assert counts["leader"] > 20, counts
    assert counts["speed"] > 60 and counts["spacing"] > 60, counts
    assert counts["capped"] == 0, counts    # nothing lowered a command (grey is also the window's own)


def colour_counts(png: Path, tolerance: int = 40) -> dict[str, int]:
    """Pixels of the screenshot within ``tolerance`` (sum of |dR|, |dG|, |dB|) of each branch colour."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=int)
    out = {}
    for code, colour in BRANCH_COLOURS.items():
        near = np.abs(rgb - np.array(colour[:3])).sum(axis=2) <= tolerance
        out[str(MODE_NAMES[code])] = int(near.sum())
    return out


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (Debian: apt-get install xvfb)")
def test_sumo_gui_colours_automated_cars_by_branch_and_leaves_human_drivers_alone(tmp_path):
    """motorway_mixed (30 % of the cars automated) after 90 s, the view on the zone's start: the automated
    cars in the branch colours, SUMO's own cars in its default yellow (at 90 s: 231 branch-coloured pixels and
    974 yellow ones, twice the bounds below)."""
    pytest.importorskip("PIL.ImageGrab")
    from PIL import Image

    png, run = tmp_path / "shot.png", tmp_path / "run"
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "gui_screenshot.py"),
                           str(ROOT / "scenarios" / "motorway_mixed.toml"), str(png), "--center", "1900", "-5",
                           "--zoom", "2000", "--exaggeration", "2", "--end", "90", "--run-dir", str(run),
                           "--timeout", "240"], capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["collisions"] == 0
    assert summary["automation"]["vehicles"] > 0 and summary["automation"]["human_vehicles"] > 0
    counts = colour_counts(png)
    assert counts["speed"] + counts["spacing"] + counts["leader"] > 100, counts
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=int)
    yellow = int((np.abs(rgb - np.array([255, 255, 0])).sum(axis=2) <= 40).sum())   # SUMO's default colour
    assert yellow > 500, yellow

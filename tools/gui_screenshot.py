#!/usr/bin/env python3
"""A screenshot of a run in sumo-gui, with the platoon coloured by the law's branch, on a headless machine.

    python tools/gui_screenshot.py SCENARIO OUT.png --center X Y [--zoom Z] [--end S] [--set KEY=VALUE ...]

Starts Xvfb on a free display (Debian's ``xvfb`` package), runs ``sumo-platoon run SCENARIO --gui-keep``
with a sumo-gui settings file whose view is centred on (X, Y) [m, network coordinates], waits until the
run folder is written, grabs the screen once it has stopped changing (the window then shows the last step),
closes sumo-gui and Xvfb, and prints the run's status.  Exit status 2 without Xvfb.  The docs' sumo-gui
pictures are made with it; ``tests/test_gui.py`` runs it and counts the branch colours in the picture.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WINDOW = (1200, 640)   # px


def settings_xml(x: float, y: float, zoom: float, exaggeration: float) -> str:
    """A sumo-gui settings file: the view on (x, y), white background, vehicles in their given colour."""
    return f"""<viewsettings>
    <viewport zoom="{zoom}" x="{x}" y="{y}"/>
    <scheme name="platoon">
        <background backgroundColor="white" showGrid="0"/>
        <vehicles vehicleMode="0" vehicleQuality="2" minVehicleSize="1.00" vehicleExaggeration="{exaggeration}"
                  showBlinker="1"/>
    </scheme>
</viewsettings>
"""


def start_xvfb(width: int, height: int) -> tuple[subprocess.Popen, str]:
    """Xvfb on the first free display from :100; its process and the display name."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise FileNotFoundError("Xvfb is not installed (Debian: apt-get install xvfb)")
    for n in range(100, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            break
    proc = subprocess.Popen([xvfb, f":{n}", "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{n}").exists():
            return proc, f":{n}"
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"Xvfb did not open display :{n}")


def wait_for_run(out: Path, proc: subprocess.Popen, timeout: float) -> dict:
    """The run's summary once it is written (the command then waits for the window to close)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        path = out / "summary.json"
        if path.is_file():
            try:
                summary = json.loads(path.read_text())
            except ValueError:
                summary = {}
            if summary.get("status") not in (None, "running"):
                return summary
        if proc.poll() is not None:
            raise RuntimeError(f"the run ended before its window could be seen (exit {proc.returncode})")
        time.sleep(0.2)
    raise TimeoutError(f"no finished summary.json in {out} after {timeout:.0f} s")


def last_frame(grab, proc: subprocess.Popen, timeout: float, settle: int = 3):
    """The screen once sumo-gui has drawn its last step: ``grab()`` every 0.2 s until ``settle`` grabs in a row are
    the same picture (the run has ended, so the window no longer changes once its last frame is drawn)."""
    t0 = time.monotonic()
    shot = grab()
    pixels, same = shot.tobytes(), 1   # same: grabs in a row that are this picture
    while same < settle:
        if proc.poll() is not None:
            raise RuntimeError(f"sumo-gui closed before its last frame could be seen (exit {proc.returncode})")
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"sumo-gui's window still changed after {timeout:.0f} s")
        time.sleep(0.2)
        shot = grab()
        now = shot.tobytes()
        same = same + 1 if now == pixels else 1
        pixels = now
    return shot


def child_pids(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc: no procps needed)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def close_window(proc: subprocess.Popen) -> None:
    """Close sumo-gui (the run's child process): the run's command then returns."""
    for pid in child_pids(proc.pid):
        os.kill(pid, 15)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def screenshot(scenario: Path, png: Path, center, zoom: float = 1500.0, exaggeration: float = 3.0,
               end: float | None = None, settings=(), run_dir: Path | None = None, delay_ms: float = 0.0,
               timeout: float = 300.0) -> dict:
    """Run ``scenario`` in sumo-gui under Xvfb, save the screen of its last step to ``png``; the summary."""
    from PIL import ImageGrab

    xvfb, display = start_xvfb(*WINDOW)
    work = Path(tempfile.mkdtemp(prefix="gui_screenshot_"))
    out = Path(run_dir) if run_dir else work / "run"
    view = work / "view.xml"
    view.write_text(settings_xml(center[0], center[1], zoom, exaggeration))
    window = f'sumo.options=["--window-size", "{WINDOW[0]},{WINDOW[1]}", "--window-pos", "0,0"]'
    cmd = [sys.executable, "-m", "sumo_platoon", "run", str(scenario), "--out", str(out), "--no-progress",
           "--gui-keep", "--gui-settings", str(view), "--delay", str(delay_ms), "--set", window]
    cmd += ["--end", str(end)] if end is not None else []
    for s in settings:
        cmd += ["--set", s]
    env = dict(os.environ, DISPLAY=display)
    run = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        summary = wait_for_run(out, run, timeout)
        last_frame(lambda: ImageGrab.grab(bbox=(0, 0, *WINDOW), xdisplay=display), run, timeout).save(png)
    finally:
        close_window(run)
        xvfb.terminate()
        xvfb.wait()
    summary["sumo_command"] = (out / "sumo_command.txt").read_text()
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--center", nargs=2, type=float, required=True, metavar=("X", "Y"))
    ap.add_argument("--zoom", type=float, default=1500.0)
    ap.add_argument("--exaggeration", type=float, default=3.0, help="vehicles drawn this many times their size")
    ap.add_argument("--end", type=float)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--run-dir", type=Path, help="keep the run folder here")
    ap.add_argument("--delay", type=float, default=0.0, metavar="MS", help="sumo-gui's delay between steps [ms]")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the run (default 300)")
    args = ap.parse_args(argv)
    try:
        summary = screenshot(args.scenario, args.png, args.center, args.zoom, args.exaggeration, args.end, args.set,
                             args.run_dir, args.delay, args.timeout)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.png}: status {summary['status']}, collisions {summary.get('collisions')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

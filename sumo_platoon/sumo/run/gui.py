"""sumo-gui: its options for a run, a display that is really there, and vehicles coloured by the law's branch.

``sumo-platoon run SCENARIO --out DIR --gui [--delay MS] [--gui-settings FILE] [--gui-keep]``
runs the scenario in sumo-gui through traci (sumo-gui is a separate program and needs a
socket).  Each step every platoon member is coloured by what the law does with it
(:data:`BRANCH_COLOURS`): the speed branch, the spacing branch, a member with nothing ahead to
follow (the leader), or a command the safety cap or a lane move lowered.  Only members whose
colour changed are sent (``vehicle.setColor``), so a steady platoon costs one comparison a step.

sumo-gui draws on an X display: :func:`display_problem` says at once why there is none (the
CLI exits with status 2), rather than letting traci restart sumo-gui for a minute.
"""
from __future__ import annotations

import os
import socket
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...control.law import CAPPED, LEADER, MODE_NAMES, SPACING, SPEED, SUMO_DRIVEN
from ...io.interrupts import SignalNote

#: RGBA of each display code (the names are :data:`~sumo_platoon.control.law.MODE_NAMES`).
BRANCH_COLOURS = {
    SPEED: (30, 120, 255, 255),      # blue: speed branch, e1' = -e1
    SPACING: (255, 140, 0, 255),     # orange: spacing branch, e2' = -e2
    SUMO_DRIVEN: (170, 170, 170, 255),   # grey: one of SUMO's models drives
    LEADER: (0, 200, 60, 255),       # green: nothing ahead to follow, v_d alone
    CAPPED: (230, 0, 40, 255),       # red: the safety cap or a lane move lowered the command
}


@dataclass(frozen=True)
class GuiOptions:
    """How a run shows itself in sumo-gui."""

    delay_ms: float = 0.0             # sumo-gui's --delay between steps [ms]
    settings: str | None = None       # a sumo-gui settings file (--gui-settings-file)
    keep: bool = False                # leave the window open at the end (the run returns when it is closed)

    def arguments(self) -> list[str]:
        """sumo-gui's options: start at once, the delay, the settings, and whether to quit at the end."""
        args = ["--start", "true", "--quit-on-end", "false" if self.keep else "true"]
        if self.delay_ms:
            args += ["--delay", repr(float(self.delay_ms))]
        if self.settings:
            args += ["--gui-settings-file", str(Path(self.settings).resolve())]
        return args


def display_problem(env=None) -> str | None:
    """Why sumo-gui could not open a window here (None: an X display answers)."""
    env = os.environ if env is None else env
    display = env.get("DISPLAY", "")
    if not display:
        return ("sumo-gui needs an X display and DISPLAY is not set; on a machine without a screen run it "
                "under Xvfb, e.g. xvfb-run -a sumo-platoon run ... --gui")
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not number.isdigit():
        return f"DISPLAY={display!r} is not an X display name (expected :0 or host:0)"
    if host in ("", "unix"):
        sock = Path(f"/tmp/.X11-unix/X{number}")
        if not sock.exists():
            return f"DISPLAY={display} but no X server listens on {sock}"
        return None
    try:
        socket.create_connection((host, 6000 + int(number)), timeout=1.0).close()
    except OSError as exc:
        return f"DISPLAY={display} but the X server at {host}:{6000 + int(number)} does not answer ({exc})"
    return None


def display_codes(state) -> np.ndarray:
    """The code of :data:`BRANCH_COLOURS` for each member of a platoon's step.

    The law's branch (speed, spacing, or SUMO's model); a member that follows nothing (its
    spacing error is NaN: the leader, or a radar that sees nothing near) is ``LEADER`` unless
    SUMO drives it; a lowered command is ``CAPPED``.
    """
    fb = state.feedback
    codes = np.asarray(fb.mode, dtype=np.int8).copy()
    alone = np.isnan(fb.spacing_error) & (codes == SPEED)
    codes[alone] = LEADER
    capped = getattr(state, "capped", None)
    if capped is not None:
        codes[capped] = CAPPED
    return codes


class BranchColours:
    """Colours every platoon member in sumo-gui by :func:`display_codes`, sending only changes."""

    def __init__(self, kernel):
        self.kernel = kernel
        self.shown: dict[str, int] = {}

    def show(self, states) -> None:
        """Colour the members of each platoon state (None entries are skipped)."""
        for st in states:
            if st is None:
                continue
            codes = display_codes(st)
            for vid, code in zip(st.ids.tolist(), codes.tolist()):
                if self.shown.get(vid) != code:
                    self.kernel.set_colour(vid, BRANCH_COLOURS[code])
                    self.shown[vid] = code

    @staticmethod
    def legend() -> str:
        """One line naming each colour."""
        return ", ".join(f"{MODE_NAMES[c]} = rgb{BRANCH_COLOURS[c][:3]}" for c in BRANCH_COLOURS)


def wait_for_window(kernel, final_dir) -> None:
    """The run folder is in place (``final_dir``): wait until the user closes sumo-gui's window, then disconnect.

    SUMO ends its own outputs then (their files were moved with the folder, still open).  A SIGINT or SIGTERM
    while the window is kept: the connection, then the window goes (sumo-gui ends its own outputs only when
    its user closes it).
    """
    def end_window(signum) -> None:
        kernel.close(wait=False)   # the window itself would stay (--quit-on-end false)
        if kernel.process is not None and kernel.process.poll() is None:
            kernel.process.terminate()

    print(f"run folder: {final_dir} written; sumo-gui stays open: close its window to end the command",
          file=sys.stderr)
    with SignalNote(end_window):   # SIGINT/SIGTERM: SUMO ends its outputs, then goes
        if kernel.process is not None:
            kernel.process.wait()
    kernel.close()

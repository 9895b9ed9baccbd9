"""A falsification folder's figures: the searches' convergence and the worst case's time-space diagram."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..io.files import write_bytes
from ..io.trajectories import read_trajectories
from .figures import MODEL_COLOURS, _axes, time_space_figure
from .plot import png_bytes

FIGURE_FILE, TIME_SPACE_FILE = "falsify.png", "worst_time_space.png"


def convergence_figure(trials: pd.DataFrame, objective: str, fail_below: float = 0.0):
    """The best robustness found so far against the simulations run, one curve per search; a dot at each
    search's first failure."""
    column = f"objective.{objective}"
    fig, ax = _axes(7.0, 4.0, "Best robustness against simulations", "simulations (trials of the search)",
                    f"lowest {objective} robustness so far")
    searches = [s for s in dict.fromkeys(trials["search"]) if s != "shrink"]
    for j, name in enumerate(searches):
        t = trials[trials["search"] == name].sort_values("trial")
        values = t[column].to_numpy(float)
        best = np.fmin.accumulate(np.where(np.isnan(values), np.inf, values))
        n = np.arange(1, len(best) + 1)
        finite = np.isfinite(best)
        colour = MODEL_COLOURS[j % len(MODEL_COLOURS)]
        ax.step(n[finite], best[finite], where="post", color=colour, label=name)
        below = np.flatnonzero(best < fail_below)
        if below.size:
            k = below[0]
            ax.plot([n[k]], [best[k]], "o", color=colour, ms=6)
            ax.annotate(f"{n[k]}", (n[k], best[k]), textcoords="offset points", xytext=(4, 4), fontsize=8,
                        color=colour)
    ax.axhline(fail_below, color="0.3", lw=0.7, ls="--")
    ax.legend(fontsize=8)
    return fig


def worst_frame(run_dir: Path) -> pd.DataFrame:
    """The worst run's vehicles for a time-space diagram: the controlled ones and its scripted cars."""
    traj = read_trajectories(run_dir, columns=["time", "index", "x", "speed"])
    path = run_dir / "scripted.csv"
    if path.is_file():
        scripted = pd.read_csv(path)
        if not scripted.empty:
            codes = {v: -1 - j for j, v in enumerate(dict.fromkeys(scripted["vehicle"]))}
            scripted = scripted.assign(index=scripted["vehicle"].map(codes))[["time", "index", "x", "speed"]]
            traj = pd.concat([traj, scripted], ignore_index=True)
    return traj


def write_figures(out_dir: Path, trials: pd.DataFrame, objective: str, fail_below: float,
                  worst_run: Path | None) -> None:
    """``falsify.png`` and (with a worst run) ``worst_time_space.png``."""
    write_bytes(out_dir / FIGURE_FILE, png_bytes(convergence_figure(trials, objective, fail_below), 120))
    if worst_run is not None and (worst_run / "summary.json").is_file():
        fig = time_space_figure(worst_frame(worst_run), title="The worst case: every vehicle's position, "
                                                             "coloured by speed (scripted cars included)")
        write_bytes(out_dir / TIME_SPACE_FILE, png_bytes(fig, 110))

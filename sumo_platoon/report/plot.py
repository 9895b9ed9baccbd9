"""``sumo-platoon plot``: a run folder's figures as PNG files (and a compare folder's, model by model).

The same figures as the report page (:mod:`.page`), from the same
:class:`~.folder.RunFolder`; each is written atomically.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Callable, NamedTuple

from ..io import run_folder as rf
from ..io.files import write_bytes
from . import figures
from .folder import RunFolder


class Drawing(NamedTuple):
    """One figure of a run: how to draw it, its alternative text and its caption on a page."""

    make: Callable
    alt: str
    caption: str


def figures_available() -> bool:
    """Whether matplotlib (the ``figures`` extra) is installed."""
    return importlib.util.find_spec("matplotlib") is not None


def run_drawings(run: RunFolder, tag: str = "", vehicles=None, standstill: float | None = None,
                 small: bool = False) -> dict[str, Drawing]:
    """The figures a run folder can show, by file stem: headway, speed, time_space, branch, lemma_1, flow_density,
    platoon_sizes (automated traffic).

    ``tag`` starts every title (a model's name on a compare page); ``vehicles`` replaces the paper's
    10, 20, ..., 100; ``standstill`` (s0 [m]) adds the standstill policy's line to the flow-density diagram;
    ``small`` draws the time-space diagram with fewer vehicles and samples (a compare page's grid).
    """
    lines = {"max_vehicles": 40, "points_per_vehicle": 200} if small else {}
    out: dict[str, Drawing] = {}
    traj, prof, T = run.traj, run.profile, run.time_headway
    length = float(run.scenario.get("platoon", {}).get("vehicle_length") or 0.0)
    bumper = None if standstill is None else standstill + length
    if traj is not None:
        shown = vehicles or [v for v in figures.shown_vehicles(traj["index"].unique()) if v > 1]
        names = ", ".join(map(str, shown)) if len(shown) <= 4 else f"{shown[0]}, {shown[1]}, ..., {shown[-1]}"
        out["headway"] = Drawing(lambda: figures.headway_figure(traj, T, prof, vehicles, title=f"{tag}time headway "
                                                                "against position"),
                                 "time headway against route position",
                                 f"Vehicles {names} as in the paper's Fig. 2b/3b, the last one in black.")
        if prof is not None:
            out["speed"] = Drawing(lambda: figures.speed_figure(traj, prof, vehicles, title=f"{tag}speed against "
                                                                "position"),
                                   "speed against route position",
                                   "Speed over v_d(x) (the paper's Fig. 2a/3a); below, v - v_d(x) around each ramp.")
        out["time_space"] = Drawing(lambda: figures.time_space_figure(traj, prof, title=f"{tag}time-space diagram",
                                                                      **lines),
                                    "time-space diagram", "Every vehicle's front bumper, coloured by its speed.")
        if run.law_drives:
            out["branch"] = Drawing(lambda: figures.branch_figure(traj, title=f"{tag}active branch of the law"),
                                    "active branch of the law",
                                    "Which branch of the switched law each vehicle used (the trajectories' mode).")
            out["lemma_1"] = Drawing(lambda: figures.delta_figure(run.per_vehicle(), run.step_tolerance(),
                                                                  title=f"{tag}Lemma 1 vehicle by vehicle"),
                                     "Lemma 1 vehicle by vehicle",
                                     "Each vehicle's first and largest delta = max(|e1|, |e2|): Lemma 1 says the "
                                     "second is never above the first.")
    if run.validation is not None and prof is not None and not run.traffic_validation:
        out["flow_density"] = Drawing(lambda: figures.flow_density_figure(run.validation, run.intervals, T,
                                                                          run.v_range(), bumper,
                                                                          title=f"{tag}flow against density at "
                                                                                "the detectors"),
                                      "flow-density diagram",
                                      "Each detector's reading, coloured by its verdict, beside Gamma*'s prediction "
                                      "there.")
    if run.platoon_sizes is not None:
        cap = (run.automation or {}).get("max_size")
        out["platoon_sizes"] = Drawing(lambda: figures.platoon_sizes_figure(run.platoon_sizes, run.platoon_events, cap,
                                                                            title=f"{tag}automated vehicles in "
                                                                                  "platoons, by platoon size"),
                                       "platoon sizes over time",
                                       "The automated vehicles in platoons of each size, stacked, from the "
                                       "sizes recorded each second (platoon_sizes.csv); the line counts every "
                                       "automated vehicle on the road (platoons.csv).")
    return out


def png_bytes(fig, dpi: int) -> bytes:
    """A figure as a 256-colour PNG: far fewer bytes than matplotlib's RGBA file, no difference to see.

    The figure is drawn once on its Agg canvas at ``dpi`` on white and its pixels quantized: ``savefig`` would draw
    it twice (once for the layout engine, once to render) and encode a PNG that is decoded again.  The figure is
    left at ``dpi`` on white (it is drawn to be written, then dropped)."""
    import io

    import numpy as np
    from PIL import Image

    fig.set_dpi(dpi)
    fig.patch.set_facecolor("white")
    fig.canvas.draw()
    pixels = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())).convert("RGB")
    small = io.BytesIO()
    pixels.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(small, format="PNG")
    return small.getvalue()


def write_run_figures(run_dir, out_dir=None, vehicles=None, standstill: float | None = None,
                      dpi: int = 120) -> list[Path]:
    """Every figure of a run folder as ``<name>.png`` in ``out_dir`` (default: the run folder); their paths."""
    run = RunFolder(run_dir)
    out = Path(out_dir or run_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, d in run_drawings(run, vehicles=vehicles, standstill=standstill).items():
        path = out / f"{name}.png"
        write_bytes(path, png_bytes(d.make(), dpi))
        written.append(path)
    return written


def compare_models(cmp_dir) -> list[str]:
    """The models of a compare folder, in the order of its ``comparison.csv``."""
    return [str(m) for m in rf.read_table(cmp_dir, rf.COMPARISON)["model"]]


def compare_drawings(runs: dict[str, RunFolder]) -> dict[str, Drawing]:
    """The figures of every model at once: the last vehicle's speed and headway, and the detectors' readings."""
    out: dict[str, Drawing] = {}
    first = next(iter(runs.values()), None)
    if first is None or first.profile is None:
        return out
    lasts = {m: r.last_vehicle() for m, r in runs.items() if r.traj is not None}
    if lasts:
        out["last_vehicle"] = Drawing(lambda: figures.models_last_vehicle_figure(lasts, first.profile,
                                                                                 first.time_headway),
                                      "the last vehicle under every model",
                                      "Only the paper's law follows the ramp of v_d; SUMO's models follow the lane "
                                      "limit, a step.")
    checked = {m: r.validation for m, r in runs.items() if r.validation is not None}
    if checked:
        out["flow_density_models"] = Drawing(lambda: figures.models_flow_density_figure(checked, first.time_headway,
                                                                                        first.v_range()),
                                             "flow-density, every model",
                                             "Each model's detector readings against the paper's q = 1/T.")
    return out


def write_compare_figures(cmp_dir, dpi: int = 120) -> list[Path]:
    """Each model's figures into its own folder, and the figures of every model at once into the compare folder."""
    cmp_dir = Path(cmp_dir)
    runs = {m: RunFolder(cmp_dir / m) for m in compare_models(cmp_dir) if rf.has(cmp_dir / m, rf.SUMMARY)}
    written = [p for m in runs for p in write_run_figures(cmp_dir / m, dpi=dpi)]
    for name, d in compare_drawings(runs).items():
        path = cmp_dir / f"{name}.png"
        write_bytes(path, png_bytes(d.make(), dpi))
        written.append(path)
    return written


def write_figures(folder, out_dir=None, vehicles=None, standstill: float | None = None) -> list[Path]:
    """``sumo-platoon plot``: a compare folder's figures, or a run folder's; MissingRunFile for anything else."""
    folder = Path(folder)
    if rf.has(folder, rf.COMPARISON):
        return write_compare_figures(folder)
    if not rf.has(folder, rf.SUMMARY):
        raise rf.MissingRunFile(folder, f"{rf.SUMMARY} (nor {rf.COMPARISON}): not a run or compare folder")
    return write_run_figures(folder, out_dir, vehicles, standstill)

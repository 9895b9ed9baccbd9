"""The figures of a run, each a function of frames and arrays returning a matplotlib Figure.

matplotlib is imported when a figure is drawn, not with this module, and every
figure gets its own Agg canvas (no pyplot, no global state), so drawing works
headless.  Colours come from the Okabe-Ito palette and from viridis, both
readable with the common colour-vision deficiencies.

Frames follow the run folder's schemas: trajectories (``time``, ``index``,
``x``, ``speed``, ``headway``, ``mode``, ``v_desired``), ``validation.csv``,
``detectors.csv``; v_d is a :class:`~sumo_platoon.control.profile.SpeedProfile`.
Long curves are thinned to the smallest and largest sample of each of about
1500 consecutive bins, so a curve that alternates every step (the law sliding
on |e1| = |e2|) still shows its whole band.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..analysis import passage, verdicts
from ..analysis.comparison import zone_from_profile
from ..control.profile import SpeedProfile

#: Okabe & Ito (2008), "Color Universal Design" (their "reddish purple" looks pink, and is called so here).
PALETTE = {"black": "#000000", "orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73", "yellow": "#F0E442",
           "blue": "#0072B2", "vermillion": "#D55E00", "pink": "#CC79A7", "grey": "#999999"}
VERDICT_COLOURS = {verdicts.HOLDS: PALETTE["blue"], verdicts.PREDICTED: PALETTE["orange"],
                   verdicts.FAILS: PALETTE["vermillion"], verdicts.NOT_REACHED: PALETTE["grey"]}
MODEL_COLOURS = [PALETTE[c] for c in ("blue", "orange", "green", "vermillion", "pink", "sky", "black", "yellow")]
#: Branches of the law as the trajectories' ``mode`` column names them, with what each means.
BRANCHES = {
    "speed": (PALETTE["blue"], "speed branch: u = v v_d'(x) - e1"),
    "spacing": (PALETTE["orange"], "spacing branch: u = (e2 + v_ahead - v)/T"),
    "sumo": (PALETTE["grey"], "SUMO's own model drives"),
}
_SPARE_COLOURS = [PALETTE[c] for c in ("sky", "yellow", "black")]   # pink marks a switching bin
#: The paper's headway range in its Fig. 2b and 3b, at T = 1 s.
PAPER_HEADWAY_RANGE = (0.98, 1.04)
ZONE_COLOUR, RAMP_COLOUR = PALETTE["pink"], "#BBBBBB"


def _figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _axes(width_in: float, height_in: float, title: str, xlabel: str, ylabel: str, empty: str | None = None):
    """A figure with one labelled axes; ``empty`` written across it (nothing to draw)."""
    fig = _figure(width_in, height_in)
    ax = fig.add_subplot()
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if empty:
        ax.text(0.5, 0.5, empty, transform=ax.transAxes, ha="center")
    return fig, ax


def shown_vehicles(indices, curves: int = 10) -> list[int]:
    """About ``curves`` evenly spaced vehicles ending with the last: 10, 20, ..., 100 of 100 as in the paper."""
    idx = sorted({int(i) for i in indices})
    if len(idx) <= curves:
        return idx
    step = max(1, round(len(idx) / curves))
    show = idx[step - 1::step]
    return show + ([idx[-1]] if show[-1] != idx[-1] else [])


def by_vehicle(traj: pd.DataFrame) -> dict[int, pd.DataFrame]:
    """Each vehicle's samples in time order, by ``index`` (one sort for all, not a mask per vehicle)."""
    order = traj.sort_values(["index", "time"], kind="stable") if "time" in traj else traj.sort_values("index")
    return {int(i): g for i, g in order.groupby("index", sort=True)}


def thin(x, y, bins: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """At most ``2*bins`` points of a curve: the smallest and largest y of each run of consecutive samples."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size <= 2 * bins:
        return x, y
    starts = np.linspace(0, x.size, bins + 1).astype(int)[:-1]
    filled = np.where(np.isfinite(y), y, np.nan)
    lo = np.fmin.reduceat(filled, starts)
    hi = np.fmax.reduceat(filled, starts)
    ends = np.append(starts[1:], x.size) - 1
    xs = np.column_stack([x[starts], x[ends]]).ravel()
    ys = np.column_stack([lo, hi]).ravel()
    return xs, ys


def _vehicle_colours(vehicles: list[int]):
    """A discrete viridis colour per follower shown, black for the last; and the mappable of its colour bar."""
    import matplotlib as mpl

    others = vehicles[:-1]
    cmap = mpl.colormaps["viridis"].resampled(max(len(others), 1))
    colours = {v: cmap(j) for j, v in enumerate(others)}
    colours[vehicles[-1]] = PALETTE["black"]
    bounds = np.arange(len(others) + 1) - 0.5
    norm = mpl.colors.BoundaryNorm(bounds, cmap.N) if len(others) > 1 else mpl.colors.Normalize(-0.5, 0.5)
    return colours, mpl.cm.ScalarMappable(norm=norm, cmap=cmap), others


def _vehicle_colourbar(fig, ax, mappable, others):
    """A colour bar of the vehicle index for four followers or more; fewer get legend entries instead."""
    if len(others) < 4:
        return
    bar = fig.colorbar(mappable, ax=ax, pad=0.01, aspect=30)
    bar.set_ticks(range(len(others)), labels=[str(v) for v in others])
    bar.set_label("vehicle index (1 = leader)")


def _curve_style(v: int, vehicles: list[int], colours: dict) -> dict:
    """A vehicle's line: the last one black and wider, drawn under the others so that it hides none of them."""
    last = v == vehicles[-1]
    return {"color": colours[v], "lw": 1.8 if last else 0.9, "zorder": 2 if last else 3}


def _vehicle_label(v: int, vehicles: list[int]) -> str | None:
    if v == vehicles[-1]:
        return f"vehicle {v} (last)"
    return f"vehicle {v}" if len(vehicles) - 1 < 4 else None


def _shade_profile(ax, profile: SpeedProfile | None, vertical: bool = True, zone: bool = False):
    """Grey spans over v_d's ramps (and the work zone when ``zone``); one legend entry each."""
    if profile is None:
        return
    span = ax.axvspan if vertical else ax.axhspan
    found = passage.ramps(profile)
    for j, (a, b, _, _) in enumerate(found):
        span(a, b, color=RAMP_COLOUR, alpha=0.35, lw=0, zorder=0, label="ramp of v_d" if j == 0 else None)
    if zone and found:
        a, b, v = zone_from_profile(profile.knots_x, profile.knots_v)
        span(a, min(b, profile.knots_x[-1]), color=ZONE_COLOUR, alpha=0.18, lw=0, zorder=0,
             label=f"work zone: v_d = {v:g} m/s")


def _robust_limits(values, keep, quantile: float = 0.002, pad: float = 0.08):
    """Axis limits over the data between two quantiles, always holding ``keep``; a share of the span as padding."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    lo_hi = [k for k in keep if np.isfinite(k)]
    if v.size:
        lo_hi += [float(np.quantile(v, quantile)), float(np.quantile(v, 1 - quantile))]
    lo, hi = min(lo_hi), max(lo_hi)
    span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.02
    return lo - pad * span, hi + pad * span


def _outside_note(ax, values, lo, hi, what: str):
    v = np.asarray(values, dtype=float)
    n = int(np.count_nonzero(np.isfinite(v) & ((v < lo) | (v > hi))))
    if n:
        ax.text(0.99, 0.02, f"{n} {what if n > 1 else what.rstrip('s')} outside the axes", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3")


# --- headway ----------------------------------------------------------------------------------
def headway_figure(traj: pd.DataFrame, time_headway: float, profile: SpeedProfile | None = None,
                   vehicles=None, band: float = 0.015, title: str | None = None):
    """Time headway against route position for vehicles 10, 20, ..., the last drawn in black (paper Fig. 2b).

    Parameters
    ----------
    traj : DataFrame
        ``index``, ``x`` [m], ``headway`` [s], ``time``.
    time_headway : float
        T [s].
    profile : SpeedProfile, optional
        v_d, to shade its ramps.
    vehicles : list of int, optional
        Vehicle indices (default :func:`shown_vehicles` of the followers).
    band : float
        Half-width of the band drawn around T, relative (0.015: T +/- 1.5 %).
    """
    T = float(time_headway)
    curves = by_vehicle(traj[traj["index"] > 1])
    if vehicles is None:   # 10, 20, ..., 100 of the whole platoon, as the paper: the leader has no headway
        vehicles = [v for v in shown_vehicles(traj["index"].unique()) if v > 1]
    vehicles = list(vehicles)
    fig, ax = _axes(9.0, 4.6, title or "Time headway against position", "route position x of the front bumper [m]",
                    "time headway (x_ahead - x)/v [s]", None if vehicles else "no follower logged")
    if not vehicles:
        return fig
    _shade_profile(ax, profile)
    lo_p, hi_p = PAPER_HEADWAY_RANGE
    paper_label = (f"paper's range [{lo_p:g}, {hi_p:g}] s (its Fig. 2b)" if T == 1.0
                   else f"paper's range [{lo_p:g}, {hi_p:g}] x T (its Fig. 2b, at T = 1 s)")
    ax.axhspan(lo_p * T, hi_p * T, color=PALETTE["sky"], alpha=0.22, lw=0, zorder=0, label=paper_label)
    ax.axhline(T, color="0.25", lw=0.8, ls=":", label=f"T = {T:g} s")
    for b in (1 - band, 1 + band):
        ax.axhline(b * T, color=PALETTE["vermillion"], lw=0.9, ls="--",
                   label=f"T +/- {100 * band:g} %" if b < 1 else None)
    colours, mappable, others = _vehicle_colours(vehicles)
    shown = []
    for v in vehicles:
        d = curves.get(v)
        d = d[d["headway"].notna()] if d is not None else None
        if d is None or d.empty:
            continue
        ax.plot(*thin(d["x"], d["headway"]), label=_vehicle_label(v, vehicles), **_curve_style(v, vehicles, colours))
        shown.append(d["headway"].to_numpy(float))
    data = np.concatenate(shown) if shown else np.array([])
    lo, hi = _robust_limits(data, [lo_p * T, hi_p * T])
    ax.set_ylim(lo, hi)
    _outside_note(ax, data, lo, hi, "samples")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
    _vehicle_colourbar(fig, ax, mappable, others)
    return fig


# --- speed ------------------------------------------------------------------------------------
def _speed_zoom(zax, ramp, curves: dict, colours: dict, last: int, profile: SpeedProfile):
    """v - v_d(x) of the shown vehicles around one ramp of v_d."""
    a, b, va, vb = ramp
    margin = max(0.3 * (b - a), 100.0)
    zax.axvspan(a, b, color=RAMP_COLOUR, alpha=0.35, lw=0, zorder=0)
    zax.axhline(0.0, color="0.4", lw=0.8)
    for v, d in curves.items():
        near = d[(d["x"] >= a - margin) & (d["x"] <= b + margin)]
        if near.empty:
            continue
        vd = near["v_desired"] if "v_desired" in near.columns else profile(near["x"].to_numpy(float))
        zax.plot(*thin(near["x"], near["speed"] - vd, 600), **_curve_style(v, [last], colours))
    zax.set_xlim(a - margin, b + margin)
    zax.set_title(f"ramp {a:.0f}-{b:.0f} m: {va:g} -> {vb:g} m/s", fontsize=9)
    zax.set_xlabel("route position x [m]", fontsize=8)
    zax.tick_params(labelsize=7)
    zax.grid(alpha=0.3)


def speed_figure(traj: pd.DataFrame, profile: SpeedProfile, vehicles=None, max_ramps: int = 4,
                 title: str | None = None):
    """Speed against route position over v_d(x) (paper Fig. 2a), and v - v_d(x) around each ramp of v_d.

    ``traj`` needs ``index``, ``x`` [m], ``speed`` [m/s], ``time`` (``v_desired`` if logged); at most
    ``max_ramps`` ramps (the first along the route) get a zoom panel.
    """
    ramp_list = passage.ramps(profile)
    zooms = ramp_list[:max_ramps]
    fig = _figure(9.0, 6.6 if zooms else 4.6)
    if zooms:
        grid = fig.add_gridspec(2, len(zooms), height_ratios=[1.5, 1])
        ax = fig.add_subplot(grid[0, :])
        zoom_axes = [fig.add_subplot(grid[1, j]) for j in range(len(zooms))]
    else:
        ax, zoom_axes = fig.add_subplot(), []
    ax.set_title(title or "Speed against position")
    ax.set_xlabel("route position x [m]")
    ax.set_ylabel("speed [m/s]")
    all_curves = by_vehicle(traj)
    vehicles = list(vehicles) if vehicles is not None else shown_vehicles(all_curves)
    kx = profile.knots_x
    x_lo, x_hi = (float(traj["x"].min()), float(traj["x"].max())) if len(traj) else (kx[0], kx[-1])
    grid_x = np.union1d(np.linspace(x_lo, x_hi, 400), kx[(kx > x_lo) & (kx < x_hi)])
    ax.plot(grid_x, profile(grid_x), color="0.25", lw=0.9, ls=(0, (4, 3)), zorder=4, label="v_d(x), desired")
    if not vehicles:
        ax.text(0.5, 0.5, "no vehicle logged", transform=ax.transAxes, ha="center")
        return fig
    colours, mappable, others = _vehicle_colours(vehicles)
    curves = {v: all_curves[v] for v in vehicles if v in all_curves}
    for v, d in curves.items():
        ax.plot(*thin(d["x"], d["speed"]), label=_vehicle_label(v, vehicles), **_curve_style(v, vehicles, colours))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    _vehicle_colourbar(fig, ax, mappable, others)
    for zax, ramp in zip(zoom_axes, zooms):
        _speed_zoom(zax, ramp, curves, colours, vehicles[-1], profile)
    if zoom_axes:
        zoom_axes[0].set_ylabel("v - v_d(x) [m/s]", fontsize=8)
    if len(ramp_list) > len(zooms):
        fig.text(0.99, 0.005, f"{len(ramp_list) - len(zooms)} more ramps not zoomed", ha="right", fontsize=7)
    return fig


# --- time-space -------------------------------------------------------------------------------
def time_space_figure(traj: pd.DataFrame, profile: SpeedProfile | None = None, max_vehicles: int = 100,
                      points_per_vehicle: int = 400, size=(9.0, 5.0), title: str | None = None):
    """Every vehicle's route position against time, coloured by its speed, over v_d's work zone and ramps.

    ``traj`` needs ``time``, ``index``, ``x``, ``speed``.  Platoons longer than
    ``max_vehicles`` are drawn with evenly chosen vehicles (the leader and the last always).
    """
    import matplotlib as mpl
    from matplotlib.collections import LineCollection

    fig, ax = _axes(*size, title or "Time-space diagram, coloured by speed", "time [s]", "route position x [m]",
                    "no trajectories logged" if traj.empty else None)
    if traj.empty:
        return fig
    _shade_profile(ax, profile, vertical=False, zone=True)
    curves = by_vehicle(traj)
    idx = np.array(sorted(curves))
    if idx.size > max_vehicles:
        idx = np.unique(idx[np.linspace(0, idx.size - 1, max_vehicles).round().astype(int)])
    segs, speeds = [], []
    for i in idx:
        d = curves[int(i)]
        step = max(1, int(np.ceil(len(d) / points_per_vehicle)))
        xy = d[["time", "x"]].to_numpy(float)[::step]
        if len(xy) < 2:
            continue
        segs.append(np.stack([xy[:-1], xy[1:]], axis=1))
        speeds.append(d["speed"].to_numpy(float)[::step][:-1])
    if segs:
        spd = np.concatenate(speeds)
        norm = mpl.colors.Normalize(float(np.nanmin(spd)), float(np.nanmax(spd)) + 1e-9)
        # cividis, because viridis stands for the vehicle index in the other figures
        lines = LineCollection(np.concatenate(segs), array=spd, cmap="cividis", norm=norm, linewidths=0.8, zorder=2)
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, pad=0.01, aspect=30).set_label("speed [m/s]")
    ax.set_xlim(float(traj["time"].min()), float(traj["time"].max()))
    ax.set_ylim(float(traj["x"].min()), float(traj["x"].max()))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
    if len(idx) < len(curves):
        ax.text(0.99, 0.02, f"{len(idx)} of {len(curves)} vehicles drawn", transform=ax.transAxes, ha="right",
                fontsize=8, color="0.3")
    return fig


# --- branch of the law ------------------------------------------------------------------------
def branch_colours(labels) -> dict[str, tuple[str, str]]:
    """Colour and legend text for each ``mode`` label; labels not known here get spare colours, then grey."""
    out, spare = {}, iter(_SPARE_COLOURS)
    for lab in labels:
        out[lab] = BRANCHES[lab] if lab in BRANCHES else (next(spare, "#DDDDDD"), str(lab))
    return out


def _branch_grid(traj: pd.DataFrame, order: list[str], max_columns: int):
    """Vehicles x time bins of branch codes: a code where one branch was used, ``len(order)`` where several."""
    mode = traj["mode"].astype(object).fillna("(none)").astype(str)
    code = pd.Series(range(len(order)), index=order)
    times = np.sort(traj["time"].unique())
    idx = np.sort(traj["index"].unique())
    full = np.full((idx.size, times.size), -1, dtype=np.int16)
    full[np.searchsorted(idx, traj["index"].to_numpy()), np.searchsorted(times, traj["time"].to_numpy())] = \
        code[mode].to_numpy()
    starts = np.linspace(0, times.size, min(times.size, max_columns) + 1).astype(int)[:-1]
    low = np.minimum.reduceat(np.where(full >= 0, full, np.int16(len(order) + 1)), starts, axis=1)
    high = np.maximum.reduceat(full, starts, axis=1)
    grid = np.where(high < 0, np.nan, np.where(low == high, low, len(order))).astype(float)
    width = float(np.median(np.diff(times[starts]))) if starts.size > 1 else 0.0
    return grid, (times[starts[0]], times[-1], idx[-1] + 0.5, idx[0] - 0.5), width, mode


def branch_figure(traj: pd.DataFrame, max_columns: int = 900, title: str | None = None):
    """Which branch of the law each vehicle used at each time (the trajectories' ``mode``).

    ``traj`` needs ``time``, ``index``, ``mode``.  Rows are vehicles (leader on
    top), columns time bins of at most ``max_columns``; a bin in which a
    vehicle used more than one branch (the law alternating step by step while
    the state slides along |e1| = |e2|) gets a colour of its own, so that
    thinning the samples cannot draw false stripes.  White: not on the road.
    """
    import matplotlib as mpl
    from matplotlib.patches import Patch

    fig, ax = _axes(9.0, 4.6, title or "Active branch of the law, per vehicle and time", "time [s]",
                    "vehicle index (1 = leader)", "no trajectories logged" if traj.empty else None)
    if traj.empty:
        return fig
    present = [str(m) for m in pd.unique(traj["mode"].astype(object).fillna("(none)"))]
    order = [b for b in BRANCHES if b in present] + sorted(b for b in present if b not in BRANCHES)
    colours = branch_colours(order)
    grid, extent, width, _ = _branch_grid(traj, order, max_columns)
    cmap = mpl.colors.ListedColormap([colours[b][0] for b in order] + [PALETTE["pink"]]).with_extremes(bad="white")
    ax.imshow(np.ma.masked_invalid(grid), aspect="auto", interpolation="nearest", cmap=cmap,
              vmin=-0.5, vmax=len(order) + 0.5, extent=extent)
    ax.yaxis.get_major_locator().set_params(integer=True)
    drawn = grid[np.isfinite(grid)]   # the legend's shares are those of the area drawn, as the eye sees them

    def share(code):
        return f"{100 * np.mean(drawn == code):.0f} %" if drawn.size else "0 %"

    handles = [Patch(color=colours[b][0], label=f"{share(j)}: {colours[b][1]}") for j, b in enumerate(order)]
    if np.any(grid == len(order)):
        handles.append(Patch(color=PALETTE["pink"], label=f"{share(len(order))}: both branches within {width:.2g} s, "
                                                          "the law switching every few steps (sliding on |e1| = |e2|)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=1, fontsize=8, frameon=False,
               title="share of the vehicles' time on the road", title_fontsize=8)
    return fig


# --- Lemma 1 vehicle by vehicle --------------------------------------------------------------------
def delta_figure(per_vehicle: pd.DataFrame, tolerance: float, title: str | None = None):
    """delta_i(t0) and the largest delta_i(t) of every vehicle (Lemma 1: never above delta_i(t0)).

    ``per_vehicle`` is :func:`sumo_platoon.analysis.theorem.delta_by_vehicle`;
    ``tolerance`` the step's error at a kink (:func:`~sumo_platoon.analysis.theorem.step_tolerance`).
    """
    fig, ax = _axes(9.0, 3.8, title or "Lemma 1 vehicle by vehicle: delta_i = max(|e1_i|, |e2_i|)",
                    "vehicle index (1 = leader)", "delta [m/s or m]",
                    "no trajectories logged" if per_vehicle.empty else None)
    if per_vehicle.empty:
        return fig
    ax.xaxis.get_major_locator().set_params(integer=True)
    i = per_vehicle["index"].to_numpy(float)
    d0 = per_vehicle["delta0"].to_numpy(float)
    dm = per_vehicle["delta_max"].to_numpy(float)
    sliding = (per_vehicle["speed_branch"] & per_vehicle["spacing_branch"]).to_numpy(bool)
    grew = dm > d0 + tolerance
    ax.fill_between(i, d0, d0 + tolerance, step="mid", color=PALETTE["sky"], alpha=0.35, lw=0,
                    label=f"delta_i(t0) + {tolerance:.3g} (one step at a kink of v_d)")
    ax.plot(i, d0, "_", ms=9, mew=1.5, color=PALETTE["black"], label="delta_i(t0), first logged sample")
    for mask, colour, label in ((~grew, PALETTE["blue"], "largest delta_i(t): within Lemma 1"),
                                (grew & sliding, PALETTE["orange"], "largest delta_i(t): grew while switching branch "
                                                                    "(sliding)"),
                                (grew & ~sliding, PALETTE["vermillion"], "largest delta_i(t): grew on one branch "
                                                                         "alone")):
        if mask.any():
            ax.plot(i[mask], dm[mask], "o", ms=4, color=colour, label=label)
    ax.set_yscale("symlog", linthresh=max(1e-3, tolerance / 4))
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3, which="both")
    fig.legend(loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    return fig


# --- flow-density -----------------------------------------------------------------------------
def _boxes_overlap(a, b, pad: float = 1.0) -> bool:
    return not (a.x1 + pad < b.x0 or b.x1 + pad < a.x0 or a.y1 + pad < b.y0 or b.y1 + pad < a.y0)


def _free_offset(ax, renderer, frame, x, y, text, taken, fontsize):
    """The first offset on growing rings around (x, y) whose label box is inside the axes and overlaps nothing."""
    angles = np.deg2rad([45, -45, 135, -135, 90, -90, 0, 180, 22, -22, 158, -158, 68, -68, 112, -112])
    for r in (9, 18, 28, 40, 54, 70, 90):
        for a in angles:
            off = (r * np.cos(a), r * np.sin(a))
            probe = ax.annotate(text, (x, y), xytext=off, textcoords="offset points", ha=_align(off)[0],
                                va=_align(off)[1], fontsize=fontsize)
            box = probe.get_window_extent(renderer)
            probe.remove()
            inside = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
            if inside and not any(_boxes_overlap(box, b) for b in taken):
                return off, r > 9
    return (9 * np.cos(angles[0]), 9 * np.sin(angles[0])), False   # nowhere free: on top of what is there


def _align(off):
    ox, oy = off
    return ("left" if ox > 1 else "right" if ox < -1 else "center",
            "bottom" if oy > 1 else "top" if oy < -1 else "center")


def place_labels(ax, xy, texts, avoid=None, fontsize: float = 8.0):
    """Annotate points ``xy`` (data coordinates) with ``texts`` so that no two labels overlap.

    Each label takes the first offset on growing rings around its point whose
    box overlaps no other label and no marker (the points and ``avoid``) and
    stays inside the axes; a label away from its point gets a thin leader line.
    Call it last: it freezes the figure's layout so the measured boxes stay true.
    """
    from matplotlib.transforms import Bbox

    fig = ax.figure
    fig.canvas.draw()
    fig.set_layout_engine("none")
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    others = np.asarray(avoid, dtype=float).reshape(-1, 2) if avoid is not None else np.empty((0, 2))
    half = 5 * fig.dpi / 72.0
    taken = [Bbox.from_bounds(px - half, py - half, 2 * half, 2 * half)
             for px, py in ax.transData.transform(np.concatenate([xy, others])) if np.isfinite(px) and np.isfinite(py)]
    notes = []
    for (x, y), text in zip(xy, texts):
        off, far = _free_offset(ax, renderer, frame, x, y, text, taken, fontsize)
        line = dict(arrowstyle="-", color="0.45", lw=0.6, shrinkA=1, shrinkB=4) if far else None
        ann = ax.annotate(text, (x, y), xytext=off, textcoords="offset points", ha=_align(off)[0], va=_align(off)[1],
                          fontsize=fontsize, zorder=7, arrowprops=line)
        taken.append(ann.get_window_extent(renderer))
        notes.append(ann)
    return notes


def _intervals_in_windows(validation: pd.DataFrame, intervals: pd.DataFrame | None):
    """SUMO's intervals lying wholly in each detector's window: densities, flows, and their periods in words."""
    iv_x, iv_y = [], []
    if intervals is None or intervals.empty:
        return iv_x, iv_y, ""
    for r in validation.itertuples():
        if np.isfinite(r.window_begin) and np.isfinite(r.window_end):
            iv = intervals[(intervals["detector"] == r.detector) & (intervals["begin"] >= r.window_begin - 1e-6)
                           & (intervals["end"] <= r.window_end + 1e-6)]
            iv_x += list(iv["density"].to_numpy(float))
            iv_y += list(iv["flow"].to_numpy(float))
    dur = (intervals["end"] - intervals["begin"]).round(3)
    period = {k: dur[intervals["kind"] == k].mode() for k in ("E1", "E2")}
    said = [f"{float(p.iloc[0]):g} s at {'loops' if k == 'E1' else 'area detectors'}" for k, p in period.items()
            if len(p)]
    return iv_x, iv_y, f" ({', '.join(said)})" if said else ""


def _marker_legend(states: set):
    """Legend entries for the marker shapes (the kind of detector) and colours (the verdicts present)."""
    from matplotlib.lines import Line2D

    words = {verdicts.HOLDS: "holds", verdicts.PREDICTED: "misses, as the theory predicts here",
             verdicts.FAILS: "fails (also crossed out)", verdicts.NOT_REACHED: "not passed completely (hollow)"}
    kinds = [Line2D([], [], ls="", marker="o", ms=8, mfc="white", color="0.2", label="loop (E1): flow checked"),
             Line2D([], [], ls="", marker="s", ms=8, mfc="white", color="0.2",
                    label="area detector (E2): density checked")]
    return kinds + [Line2D([], [], ls="", marker="o", ms=8, color=c, mfc=c if s != verdicts.NOT_REACHED else "white",
                           label=words[s]) for s, c in VERDICT_COLOURS.items() if s in states]


def _paper_line(ax, time_headway: float, v_range, bumper: float | None):
    """The paper's q = 1/T over the densities of v_d's range, and the standstill policy's line for a ``bumper``."""
    T = float(time_headway)
    q = 3600.0 / T
    k = sorted(1000.0 / (T * np.asarray(v_range, dtype=float)))
    ax.plot(k, [q, q], color="0.3", lw=1.5, ls="--", zorder=1,
            label=f"paper: q = 1/T = {q:.0f} veh/h for v_d from {min(v_range):g} to {max(v_range):g} m/s")
    if bumper is not None:   # q = v/(c + T v) with k = q/v: q = (1 - c k)/T
        kb = np.linspace(0.0, 1000.0 / bumper if bumper > 0 else max(k) * 1.5, 50)
        ax.plot(kb, (1.0 - bumper * kb / 1000.0) * q, color=PALETTE["black"], lw=1.0, ls="-.", zorder=1,
                label=f"standstill policy: q = (1 - k c)/T, c = {bumper:g} m")
    return list(k), [q]


def flow_density_figure(validation: pd.DataFrame, intervals: pd.DataFrame | None, time_headway: float,
                        v_range: tuple[float, float], bumper: float | None = None, title: str | None = None):
    """Flow against density at the detectors: measured, SUMO's intervals, Gamma*'s and the paper's prediction.

    Parameters
    ----------
    validation : DataFrame
        ``validation.csv``: ``detector``, ``kind``, ``density`` [veh/km], ``flow`` [veh/h], ``density_target``,
        ``flow_target`` (Gamma* at the detector), ``window_begin``, ``window_end`` [s], ``verdict``.
    intervals : DataFrame or None
        ``detectors.csv``: the intervals wholly inside each detector's window are drawn.
    time_headway : float
        T [s].
    v_range : (float, float)
        Lowest and highest v_d [m/s]: the paper's line q = 1/T runs over their densities 1/(T v_d).
    bumper : float, optional
        Also draw the standstill policy's steady states for a front-to-front offset c = s0 + L [m].
    """
    fig, ax = _axes(9.0, 5.0, title or "Flow against density at SUMO's detectors", "density k [veh/km]",
                    "flow q [veh/h]")
    xs, ys = _paper_line(ax, time_headway, v_range, bumper)
    iv_x, iv_y, said = _intervals_in_windows(validation, intervals)
    if iv_x:
        ax.plot(iv_x, iv_y, ".", ms=3, color="0.55", alpha=0.5, zorder=2,
                label=f"SUMO's own readings{said} while the platoon passed each detector")
    v = validation[validation["density"].notna() & validation["flow"].notna()]
    ax.plot(v["density_target"], v["flow_target"], "+", ms=11, mew=1.6, color=PALETTE["black"], zorder=4,
            label="Gamma* at the detector (exact passage headway), dotted to its reading")
    xs += list(v["density_target"]) + list(v["density"])
    ys += list(v["flow_target"]) + list(v["flow"])
    for r in v.itertuples():
        ax.plot([r.density, r.density_target], [r.flow, r.flow_target], ":", lw=0.9, color="0.35", zorder=3)
        colour = VERDICT_COLOURS.get(r.verdict, PALETTE["grey"])
        ax.plot(r.density, r.flow, "o" if r.kind == "E1" else "s", ms=9, mew=1.8, color=colour,
                mfc=colour if r.verdict != verdicts.NOT_REACHED else "white", alpha=0.9, zorder=5)
        if r.verdict == verdicts.FAILS:
            ax.plot(r.density, r.flow, "x", ms=15, mew=2.2, color=PALETTE["vermillion"], zorder=6)
    lo, hi = _robust_limits(np.asarray(iv_y, dtype=float), ys, quantile=0.01, pad=0.12)
    ax.set_ylim(lo, hi + 0.1 * (hi - lo))
    ax.set_xlim(*_robust_limits(np.asarray(iv_x, dtype=float), xs, quantile=0.01, pad=0.1))
    _outside_note(ax, np.asarray(ys + iv_y, dtype=float), *ax.get_ylim(), "readings")
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    fig.legend(handles=handles + _marker_legend(set(v["verdict"])), loc="outside lower center", ncol=2, fontsize=8,
               frameon=False)
    place_labels(ax, v[["density", "flow"]].to_numpy(float), list(v["detector"].astype(str)),
                 avoid=v[["density_target", "flow_target"]].to_numpy(float))
    return fig


# --- compare folders --------------------------------------------------------------------------
def _model_style(j: int) -> dict:
    return {"color": MODEL_COLOURS[j % len(MODEL_COLOURS)], "ls": ["-", "--", "-.", ":"][(j // len(MODEL_COLOURS)) % 4]
            if j else "-", "lw": 1.8 if j == 0 else 1.1, "zorder": 3 if j == 0 else 2}


def models_last_vehicle_figure(last_by_model: dict, profile: SpeedProfile, time_headway: float,
                               title: str | None = None):
    """The last vehicle's speed (over v_d) and time headway against route position under each model.

    ``last_by_model`` maps a model name to its last vehicle's trajectory (``x``, ``speed``, ``headway``, ``time``).
    """
    fig = _figure(9.0, 6.4)
    a1, a2 = fig.subplots(2, 1, sharex=True)
    fig.suptitle(title or "The last vehicle under every model")
    frames = {m: d.sort_values("time") for m, d in last_by_model.items() if len(d)}
    kx = profile.knots_x
    lo = min((float(d["x"].min()) for d in frames.values()), default=float(kx[0]))
    hi = max((float(d["x"].max()) for d in frames.values()), default=float(kx[-1]))
    gx = np.union1d(np.linspace(lo, hi, 400), kx[(kx > lo) & (kx < hi)])
    a1.plot(gx, profile(gx), color="0.6", lw=5, alpha=0.6, zorder=1, label="v_d(x), desired")
    heads = []
    for j, (model, d) in enumerate(frames.items()):
        a1.plot(*thin(d["x"], d["speed"]), label=model, **_model_style(j))
        h = d[d["headway"].notna()]
        a2.plot(*thin(h["x"], h["headway"]), **_model_style(j))
        heads.append(h["headway"].to_numpy(float))
    for ax in (a1, a2):
        _shade_profile(ax, profile)
        ax.grid(alpha=0.3)
    T = float(time_headway)
    a2.axhline(T, color="0.25", lw=0.8, ls=":")
    data = np.concatenate(heads) if heads else np.array([])
    lo_h, hi_h = _robust_limits(data, [0.95 * T, 1.05 * T], quantile=0.01)
    a2.set_ylim(max(lo_h, 0.0), min(hi_h, 5.0 * T))
    _outside_note(a2, data, *a2.get_ylim(), "samples")
    a1.set_ylabel("speed [m/s]")
    a2.set_ylabel(f"time headway [s] (dotted: T = {T:g} s)")
    a2.set_xlabel("route position x [m]")
    fig.legend(*a1.get_legend_handles_labels(), loc="outside right upper", fontsize=8, frameon=False)
    return fig


def models_flow_density_figure(validation_by_model: dict, time_headway: float, v_range: tuple[float, float],
                               title: str | None = None):
    """Every model's detector readings in one flow-density diagram, over the paper's q = 1/T.

    ``validation_by_model`` maps a model to its ``validation.csv``.
    """
    from matplotlib.lines import Line2D

    fig, ax = _axes(9.0, 4.8, title or "Flow against density at the detectors, every model", "density k [veh/km]",
                    "flow q [veh/h]")
    xs, ys = _paper_line(ax, time_headway, v_range, None)
    for j, (model, v) in enumerate(validation_by_model.items()):
        v = v[v["density"].notna() & v["flow"].notna()]
        c = MODEL_COLOURS[j % len(MODEL_COLOURS)]
        for r in v.itertuples():
            ax.plot(r.density, r.flow, "o" if r.kind == "E1" else "s", ms=7, color=c, alpha=0.85, zorder=4,
                    mfc="white" if r.verdict == verdicts.NOT_REACHED else c)
        ax.plot([], [], "o", color=c, label=model)
        xs += list(v["density"])
        ys += list(v["flow"])
    ax.set_ylim(*_robust_limits([], ys, pad=0.1))
    ax.set_xlim(*_robust_limits([], xs, pad=0.08))
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], ls="", marker="o", color="0.3", label="loop (E1)"),
                Line2D([], [], ls="", marker="s", color="0.3", label="area detector (E2)"),
                Line2D([], [], ls="", marker="o", color="0.3", mfc="white", label="hollow: not passed completely")]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
    return fig


# --- platoons that form and split (automated traffic) -----------------------------------------------
def platoon_sizes_figure(sizes: pd.DataFrame, events: pd.DataFrame | None = None, max_size: int | None = None,
                         bins: int = 300, title: str | None = None):
    """The automated vehicles in platoons of each size against time, stacked, under those on the road.

    Parameters
    ----------
    sizes : DataFrame
        ``platoon_sizes.csv``: ``time`` [s], ``platoon``, ``size`` (every platoon of two or more, each second).
    events : DataFrame, optional
        ``platoons.csv``: ``time`` [s], ``event``; its enters and leaves give the line of the automated vehicles
        on the road (the space between the line and the stack: vehicles driving alone).
    max_size : int, optional
        The size cap, named in the legend.
    bins : int
        At most this many time bins: a longer run is drawn as the mean over a few seconds.
    """
    import matplotlib as mpl
    from matplotlib.lines import Line2D

    from ..analysis.formation import on_road, size_groups, vehicles_by_size

    fig, ax = _axes(9.0, 4.6, title or "Automated vehicles in platoons, by platoon size", "time [s]",
                    "automated vehicles", "no platoon of two or more formed" if sizes.empty else None)
    if sizes.empty:
        return fig
    grid, seen, vehicles = vehicles_by_size(sizes["time"], sizes["size"])
    width = max(1, int(np.ceil(grid.size / bins)))
    if width > 1:   # the mean over ``width`` seconds
        starts = np.arange(0, grid.size, width)
        vehicles = np.add.reduceat(vehicles, starts, axis=0) / np.diff(np.append(starts, grid.size))[:, None]
        grid = grid[starts] + 0.5 * (width - 1)
    groups = size_groups(seen)
    cmap = mpl.colormaps["viridis"].resampled(max(len(groups), 2))
    bottom, patches = np.zeros(grid.size), []
    for j, (lo, hi) in enumerate(groups):
        top = bottom + vehicles[:, (seen >= lo) & (seen <= hi)].sum(axis=1)
        name = f"{lo}" if lo == hi else f"{lo}-{hi}"
        patches.append(ax.fill_between(grid, bottom, top, step="mid", color=cmap(j), lw=0,
                                       label=name + (" (the cap)" if hi == max_size else "")))
        bottom = top
    ax.margins(x=0)
    ax.grid(alpha=0.3)
    size_legend = ax.legend(handles=patches[::-1], fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                            frameon=False, title="platoon size" + (f", cap {max_size}" if max_size else ""),
                            title_fontsize=8)
    if events is not None and not events.empty:
        span = np.arange(min(float(events["time"].min()), grid[0]), max(float(events["time"].max()), grid[-1]) + 1.0)
        ax.plot(span, on_road(events["time"], events["event"], span), color=PALETTE["black"], lw=1.0,
                drawstyle="steps-post")
        ax.add_artist(size_legend)
        ax.legend(handles=[Line2D([], [], color=PALETTE["black"], lw=1.0, label="automated vehicles on the road;\n"
                                                                             "between it and the stack:\n"
                                                                             "those driving alone")],
                  fontsize=8, loc="lower left", bbox_to_anchor=(1.01, 0.0), frameon=False)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("time [s]" + (f"; the stack is the mean over {width} s" if width > 1 else ""))
    return fig

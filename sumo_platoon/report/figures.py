"""The figures of a run, each a function of frames and arrays returning a matplotlib Figure.

matplotlib is imported when a figure is drawn, not with this module, and every
figure gets its own Agg canvas (no pyplot, no global state), so drawing works
headless and in threads.  Colours come from the Okabe-Ito palette and from
viridis, both readable with the common colour-vision deficiencies.

Frames follow the run folder's schemas (README, "The run folder"):
trajectories (``time``, ``index``, ``x``, ``speed``, ``headway``, ``mode``,
``v_desired``), ``profile.csv`` (``x``, ``v_desired``), ``detectors.csv``, and a
verdict table (:func:`sumo_platoon.report.verdict_table`).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from . import passage

#: Okabe & Ito (2008), "Color Universal Design".
PALETTE = {"black": "#000000", "orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73", "yellow": "#F0E442",
           "blue": "#0072B2", "vermillion": "#D55E00", "purple": "#CC79A7", "grey": "#999999"}
VERDICT_COLOURS = {passage.HOLDS: PALETTE["blue"], passage.PREDICTED: PALETTE["orange"],
                   passage.FAILS: PALETTE["vermillion"], passage.NOT_REACHED: PALETTE["grey"]}
#: Branches of the law as the trajectories' ``mode`` column names them, with what each means.
BRANCHES = {
    "speed": (PALETTE["blue"], "speed branch: u = v v_d'(x) - e1"),
    "spacing": (PALETTE["orange"], "spacing branch: u = (e2 + v_ahead - v)/T"),
    "leader": (PALETTE["green"], "leader (no vehicle ahead)"),
    "capped": (PALETTE["vermillion"], "capped (safety or actuator limit)"),
    "sumo": (PALETTE["grey"], "SUMO's own model drives"),
}
_SPARE_COLOURS = [PALETTE[c] for c in ("sky", "yellow", "black")]   # purple marks a switching bin
#: The paper's headway range in its Fig. 2b and 3b, at T = 1 s.
PAPER_HEADWAY_RANGE = (0.98, 1.04)
ZONE_COLOUR, RAMP_COLOUR = PALETTE["purple"], "#BBBBBB"


def _figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def shown_vehicles(indices, curves: int = 10) -> list[int]:
    """About ``curves`` evenly spaced vehicles ending with the last: 10, 20, ..., 100 of 100 as in the paper."""
    idx = sorted({int(i) for i in indices})
    if len(idx) <= curves:
        return idx
    step = max(1, round(len(idx) / curves))
    show = idx[step - 1::step]
    return show + ([idx[-1]] if show[-1] != idx[-1] else [])


def _vehicle_colours(vehicles: list[int]):
    """A discrete viridis colour per follower shown, black for the last; and the mappable of its colour bar."""
    import matplotlib as mpl

    others = vehicles[:-1]
    cmap = mpl.colormaps["viridis"].resampled(max(len(others), 1))
    colours = {v: cmap(j) for j, v in enumerate(others)}
    colours[vehicles[-1]] = PALETTE["black"]
    bounds = np.arange(len(others) + 1) - 0.5
    norm = mpl.colors.BoundaryNorm(bounds, cmap.N) if len(others) > 1 else mpl.colors.Normalize(-0.5, 0.5)
    mappable = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    return colours, mappable, others


def _vehicle_colourbar(fig, ax, mappable, others):
    """A colour bar of the vehicle index for four followers or more; fewer get legend entries instead."""
    if len(others) < 4:
        return
    bar = fig.colorbar(mappable, ax=ax, pad=0.01, aspect=30)
    bar.set_ticks(range(len(others)), labels=[str(v) for v in others])
    bar.set_label("vehicle index (1 = leader)")


def _vehicle_label(v: int, vehicles: list[int]) -> str | None:
    if v == vehicles[-1]:
        return f"vehicle {v} (last)"
    return f"vehicle {v}" if len(vehicles) - 1 < 4 else None


def _shade_profile(ax, profile: pd.DataFrame | None, vertical: bool = True, zone: bool = False):
    """Grey spans over v_d's ramps (and the work zone when ``zone``); legend entries once."""
    if profile is None or profile.empty:
        return
    span = ax.axvspan if vertical else ax.axhspan
    kx, kv = profile["x"].to_numpy(float), profile["v_desired"].to_numpy(float)
    for j, (a, b, _, _) in enumerate(passage.ramps(kx, kv)):
        span(a, b, color=RAMP_COLOUR, alpha=0.35, lw=0, zorder=0, label="ramp of v_d" if j == 0 else None)
    if zone and len(passage.ramps(kx, kv)):
        for j, (a, b) in enumerate(passage.work_zones(kx, kv)):
            span(a, b, color=ZONE_COLOUR, alpha=0.18, lw=0, zorder=0,
                 label=f"work zone: v_d = {kv.min():g} m/s" if j == 0 else None)


def _robust_limits(values, keep, quantile: float = 0.002, pad: float = 0.08):
    """Axis limits over the data between two quantiles, always holding ``keep``; a share of the span as padding."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    keep = [k for k in keep if np.isfinite(k)]
    lo_hi = list(keep)
    if v.size:
        lo_hi += [float(np.quantile(v, quantile)), float(np.quantile(v, 1 - quantile))]
    lo, hi = min(lo_hi), max(lo_hi)
    span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.02
    return lo - pad * span, hi + pad * span


def _outside_note(ax, values, lo, hi, what: str):
    v = np.asarray(values, dtype=float)
    n = int(np.count_nonzero(np.isfinite(v) & ((v < lo) | (v > hi))))
    if n:
        said = what if n > 1 else what.rstrip("s")
        ax.text(0.99, 0.02, f"{n} {said} outside the axes", transform=ax.transAxes, ha="right", va="bottom",
                fontsize=8, color="0.3")


# --- headway ----------------------------------------------------------------------------------
def headway_figure(traj: pd.DataFrame, time_headway: float, profile: pd.DataFrame | None = None,
                   vehicles=None, band: float = 0.015, title: str | None = None):
    """Time headway against route position for vehicles 10, 20, ..., the last drawn in black (paper Fig. 2b).

    Parameters
    ----------
    traj : DataFrame
        ``index``, ``x`` [m], ``headway`` [s] (and ``time`` to order the samples).
    time_headway : float
        T [s].
    profile : DataFrame, optional
        v_d's knots, to shade its ramps.
    vehicles : list of int, optional
        Vehicle indices (default :func:`shown_vehicles`).
    band : float
        Half-width of the band drawn around T, relative (0.015: T +/- 1.5 %).
    """
    T = float(time_headway)
    fig = _figure(9.0, 4.6)
    ax = fig.add_subplot()
    followers = traj[traj["index"] > 1]
    if vehicles is None:
        vehicles = [v for v in shown_vehicles(traj["index"].unique()) if v > 1]
    vehicles = list(vehicles)
    ax.set_xlabel("route position x of the front bumper [m]")
    ax.set_ylabel("time headway (x_ahead - x)/v [s]")
    ax.set_title(title or "Time headway against position")
    if not vehicles:
        ax.text(0.5, 0.5, "no follower logged", transform=ax.transAxes, ha="center")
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
        d = followers[followers["index"] == v]
        d = d.sort_values("time") if "time" in d.columns else d
        d = d[d["headway"].notna()]
        if d.empty:
            continue
        last = v == vehicles[-1]
        ax.plot(d["x"], d["headway"], color=colours[v], lw=1.8 if last else 0.9, zorder=3 if last else 2,
                label=_vehicle_label(v, vehicles))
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
def speed_figure(traj: pd.DataFrame, profile: pd.DataFrame, vehicles=None, max_ramps: int = 4,
                 title: str | None = None):
    """Speed against route position over v_d(x) (paper Fig. 2a), and v - v_d(x) around each ramp of v_d.

    Parameters
    ----------
    traj : DataFrame
        ``index``, ``x`` [m], ``speed`` [m/s], ``time``; ``v_desired`` [m/s] if logged.
    profile : DataFrame
        v_d's knots ``x``, ``v_desired``.
    vehicles : list of int, optional
        Vehicle indices (default :func:`shown_vehicles`).
    max_ramps : int
        At most this many ramps get a zoom panel (the first ones along the route).
    """
    kx, kv = profile["x"].to_numpy(float), profile["v_desired"].to_numpy(float)
    ramp_list = passage.ramps(kx, kv) if len(kx) else []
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
    vehicles = list(vehicles) if vehicles is not None else shown_vehicles(traj["index"].unique())
    x_lo = float(traj["x"].min()) if len(traj) else float(kx.min())
    x_hi = float(traj["x"].max()) if len(traj) else float(kx.max())
    grid_x = np.union1d(np.linspace(x_lo, x_hi, 400), kx[(kx > x_lo) & (kx < x_hi)])
    v_d = passage.desired_speed(grid_x, kx, kv)
    ax.plot(grid_x, v_d, color="0.6", lw=5, alpha=0.6, zorder=1, solid_capstyle="butt", label="v_d(x), desired")
    if not vehicles:
        ax.text(0.5, 0.5, "no vehicle logged", transform=ax.transAxes, ha="center")
        return fig
    colours, mappable, others = _vehicle_colours(vehicles)
    per_vehicle = {}
    for v in vehicles:
        d = traj[traj["index"] == v]
        d = d.sort_values("time") if "time" in d.columns else d
        if d.empty:
            continue
        per_vehicle[v] = d
        last = v == vehicles[-1]
        ax.plot(d["x"], d["speed"], color=colours[v], lw=1.6 if last else 0.9, zorder=3 if last else 2,
                label=_vehicle_label(v, vehicles))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    _vehicle_colourbar(fig, ax, mappable, others)
    for zax, (a, b, va, vb) in zip(zoom_axes, zooms):
        margin = max(0.3 * (b - a), 100.0)
        zax.axvspan(a, b, color=RAMP_COLOUR, alpha=0.35, lw=0, zorder=0)
        zax.axhline(0.0, color="0.4", lw=0.8)
        for v, d in per_vehicle.items():
            near = d[(d["x"] >= a - margin) & (d["x"] <= b + margin)]
            if near.empty:
                continue
            vd = near["v_desired"] if "v_desired" in near.columns else passage.desired_speed(near["x"], kx, kv)
            zax.plot(near["x"], near["speed"] - vd, color=colours[v], lw=1.4 if v == vehicles[-1] else 0.8)
        zax.set_xlim(a - margin, b + margin)
        zax.set_title(f"ramp {a:.0f}-{b:.0f} m: {va:g} -> {vb:g} m/s", fontsize=9)
        zax.set_xlabel("route position x [m]", fontsize=8)
        zax.tick_params(labelsize=7)
        zax.grid(alpha=0.3)
    if zoom_axes:
        zoom_axes[0].set_ylabel("v - v_d(x) [m/s]", fontsize=8)
    if len(ramp_list) > len(zooms):
        fig.text(0.99, 0.005, f"{len(ramp_list) - len(zooms)} more ramps not zoomed", ha="right", fontsize=7)
    return fig


# --- time-space -------------------------------------------------------------------------------
def _thin(d: pd.DataFrame, points: int) -> pd.DataFrame:
    step = max(1, int(np.ceil(len(d) / points)))
    return d.iloc[::step] if step > 1 else d


def time_space_figure(traj: pd.DataFrame, profile: pd.DataFrame | None = None, max_vehicles: int = 150,
                      points_per_vehicle: int = 600, title: str | None = None):
    """Every vehicle's route position against time, coloured by its speed, over v_d's work zone and ramps.

    ``traj`` needs ``time``, ``index``, ``x``, ``speed``.  Platoons longer than
    ``max_vehicles`` are drawn with evenly chosen vehicles (the leader and the last always).
    """
    import matplotlib as mpl
    from matplotlib.collections import LineCollection

    fig = _figure(9.0, 5.0)
    ax = fig.add_subplot()
    ax.set_title(title or "Time-space diagram, coloured by speed")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("route position x [m]")
    if traj.empty:
        ax.text(0.5, 0.5, "no trajectories logged", transform=ax.transAxes, ha="center")
        return fig
    _shade_profile(ax, profile, vertical=False, zone=True)
    idx = np.sort(traj["index"].unique())
    if idx.size > max_vehicles:
        idx = np.unique(np.concatenate([idx[np.linspace(0, idx.size - 1, max_vehicles).round().astype(int)]]))
    segs, speeds = [], []
    for i in idx:
        d = _thin(traj[traj["index"] == i].sort_values("time"), points_per_vehicle)
        if len(d) < 2:
            continue
        xy = d[["time", "x"]].to_numpy(float)
        segs.append(np.stack([xy[:-1], xy[1:]], axis=1))
        speeds.append(d["speed"].to_numpy(float)[:-1])
    if segs:
        seg = np.concatenate(segs)
        spd = np.concatenate(speeds)
        norm = mpl.colors.Normalize(float(np.nanmin(spd)), float(np.nanmax(spd)) + 1e-9)
        # cividis, because viridis stands for the vehicle index in the other figures
        lines = LineCollection(seg, array=spd, cmap="cividis", norm=norm, linewidths=0.8, zorder=2)
        ax.add_collection(lines)
        bar = fig.colorbar(lines, ax=ax, pad=0.01, aspect=30)
        bar.set_label("speed [m/s]")
    ax.set_xlim(float(traj["time"].min()), float(traj["time"].max()))
    ax.set_ylim(float(traj["x"].min()), float(traj["x"].max()))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
    if len(idx) < traj["index"].nunique():
        ax.text(0.99, 0.02, f"{len(idx)} of {traj['index'].nunique()} vehicles drawn", transform=ax.transAxes,
                ha="right", fontsize=8, color="0.3")
    return fig


# --- branch of the law ------------------------------------------------------------------------
def branch_colours(labels) -> dict[str, tuple[str, str]]:
    """Colour and legend text for each ``mode`` label; labels not known here get spare colours, then grey."""
    out, spare = {}, iter(_SPARE_COLOURS)
    for lab in labels:
        if lab in BRANCHES:
            out[lab] = BRANCHES[lab]
        else:
            out[lab] = (next(spare, "#DDDDDD"), str(lab))
    return out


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

    fig = _figure(9.0, 4.6)
    ax = fig.add_subplot()
    ax.set_title(title or "Active branch of the law, per vehicle and time")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("vehicle index (1 = leader)")
    if traj.empty:
        ax.text(0.5, 0.5, "no trajectories logged", transform=ax.transAxes, ha="center")
        return fig
    mode = traj["mode"].astype(object).where(traj["mode"].notna(), "(none)").astype(str)
    present = list(pd.unique(mode))
    order = [b for b in BRANCHES if b in present] + sorted(b for b in present if b not in BRANCHES)
    colours = branch_colours(order)
    code = pd.Series(range(len(order)), index=order)
    times = np.sort(traj["time"].unique())
    idx = np.sort(traj["index"].unique())
    full = np.full((idx.size, times.size), -1, dtype=np.int16)
    full[np.searchsorted(idx, traj["index"].to_numpy()), np.searchsorted(times, traj["time"].to_numpy())] = \
        code[mode].to_numpy()
    bins = min(times.size, max_columns)
    starts = np.linspace(0, times.size, bins + 1).astype(int)[:-1]
    big = np.int16(len(order) + 1)
    low = np.minimum.reduceat(np.where(full >= 0, full, big), starts, axis=1)
    high = np.maximum.reduceat(full, starts, axis=1)
    mixed = len(order)
    grid = np.where(high < 0, np.nan, np.where(low == high, low, mixed)).astype(float)
    cmap = mpl.colors.ListedColormap([colours[b][0] for b in order] + [PALETTE["purple"]]).with_extremes(bad="white")
    t_edges = np.append(times[starts], times[-1])
    width = float(np.median(np.diff(times[starts]))) if starts.size > 1 else 0.0
    ax.imshow(np.ma.masked_invalid(grid), aspect="auto", interpolation="nearest", cmap=cmap,
              vmin=-0.5, vmax=mixed + 0.5, extent=(t_edges[0], t_edges[-1], idx[-1] + 0.5, idx[0] - 0.5))
    share = mode.value_counts(normalize=True)
    handles = [Patch(color=colours[b][0], label=f"{colours[b][1]} ({100 * share[b]:.0f} % of samples)")
               for b in order]
    if np.any(grid == mixed):
        handles.append(Patch(color=PALETTE["purple"],
                             label=f"both within {width:.2g} s: the law switches every few steps "
                                   "(sliding on |e1| = |e2|)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 2), fontsize=8, frameon=False)
    return fig


# --- flow-density -----------------------------------------------------------------------------
def _boxes_overlap(a, b, pad: float = 1.0) -> bool:
    return not (a.x1 + pad < b.x0 or b.x1 + pad < a.x0 or a.y1 + pad < b.y0 or b.y1 + pad < a.y0)


def place_labels(ax, xy, texts, avoid=None, fontsize: float = 8.0):
    """Annotate points ``xy`` (data coordinates) with ``texts`` so that no two labels overlap.

    Tries offsets on growing rings around each point and keeps the first whose
    box overlaps no other label, no marker (the points and ``avoid``) and stays
    inside the axes; a label away from its point gets a thin leader line.
    Call it last: it freezes the figure's layout so the measured boxes stay
    true.  Returns the annotations.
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
    markers = [Bbox.from_bounds(px - half, py - half, 2 * half, 2 * half)
               for px, py in ax.transData.transform(np.concatenate([xy, others]))
               if np.isfinite(px) and np.isfinite(py)]
    placed, notes = [], []
    angles = np.deg2rad([45, -45, 135, -135, 90, -90, 0, 180, 22, -22, 158, -158, 68, -68, 112, -112])
    rings = (9, 18, 28, 40, 54, 70, 90)

    def align(ox, oy):
        return ("left" if ox > 1 else "right" if ox < -1 else "center",
                "bottom" if oy > 1 else "top" if oy < -1 else "center")

    for (x, y), text in zip(xy, texts):
        chosen = None
        for r in rings:
            for a in angles:
                off = (r * np.cos(a), r * np.sin(a))
                ha, va = align(*off)
                probe = ax.annotate(text, (x, y), xytext=off, textcoords="offset points", ha=ha, va=va,
                                    fontsize=fontsize)
                box = probe.get_window_extent(renderer)
                probe.remove()
                inside = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
                if inside and not any(_boxes_overlap(box, b) for b in placed + markers):
                    chosen = (off, box, r)
                    break
            if chosen:
                break
        if chosen is None:   # nowhere free: the first place, on top of what is there
            off = (rings[0] * np.cos(angles[0]), rings[0] * np.sin(angles[0]))
            chosen = (off, None, rings[0])
        off, box, r = chosen
        ha, va = align(*off)
        line = dict(arrowstyle="-", color="0.45", lw=0.6, shrinkA=1, shrinkB=4) if r > rings[0] else None
        ann = ax.annotate(text, (x, y), xytext=off, textcoords="offset points", ha=ha, va=va, fontsize=fontsize,
                          zorder=7, arrowprops=line)
        placed.append(box if box is not None else ann.get_window_extent(renderer))
        notes.append(ann)
    return notes


def _intervals_in_windows(verdicts: pd.DataFrame, intervals: pd.DataFrame | None):
    """SUMO's intervals lying wholly in each detector's window: densities, flows, and their periods in words."""
    iv_x, iv_y = [], []
    if intervals is None or intervals.empty:
        return iv_x, iv_y, ""
    for r in verdicts.itertuples():
        if np.isfinite(r.window_begin) and np.isfinite(r.window_end):
            iv = intervals[(intervals["detector"] == r.detector) & (intervals["begin"] >= r.window_begin - 1e-6)
                           & (intervals["end"] <= r.window_end + 1e-6)]
            iv_x += list(iv["density"].to_numpy(float))
            iv_y += list(iv["flow"].to_numpy(float))
    dur = (intervals["end"] - intervals["begin"]).round(3)
    period = {k: dur[intervals["kind"] == k].mode() for k in ("E1", "E2")} if "kind" in intervals else {}
    said = [f"{float(p.iloc[0]):g} s at {'loops' if k == 'E1' else 'area detectors'}"
            for k, p in period.items() if len(p)]
    return iv_x, iv_y, f" ({', '.join(said)})" if said else ""


def _marker_legend(states: set):
    """Legend entries for the marker shapes (the kind of detector) and colours (the verdicts present)."""
    from matplotlib.lines import Line2D

    words = {passage.HOLDS: "holds", passage.PREDICTED: "misses, as the theory predicts here",
             passage.FAILS: "fails (also crossed out)", passage.NOT_REACHED: "not passed completely"}
    kinds = [Line2D([], [], ls="", marker="o", ms=8, mfc="white", color="0.2", label="loop (E1): flow checked"),
             Line2D([], [], ls="", marker="s", ms=8, mfc="white", color="0.2",
                    label="area detector (E2): density checked")]
    return kinds + [Line2D([], [], ls="", marker="o", ms=8, color=c, mfc=c if s != passage.NOT_REACHED else "white",
                           label=words[s]) for s, c in VERDICT_COLOURS.items() if s in states]


def flow_density_figure(verdicts: pd.DataFrame, intervals: pd.DataFrame | None, time_headway: float,
                        v_range: tuple[float, float], title: str | None = None):
    """Flow against density at the detectors: measured, SUMO's intervals, Gamma*'s and the paper's prediction.

    Parameters
    ----------
    verdicts : DataFrame
        One row per detector: ``detector``, ``kind``, ``density`` [veh/km], ``flow`` [veh/h] as measured,
        ``gamma_density``, ``gamma_flow`` (Gamma* at the detector), ``window_begin``, ``window_end`` [s],
        ``state`` (the verdict).
    intervals : DataFrame or None
        ``detectors.csv``: the intervals wholly inside each detector's window are drawn.
    time_headway : float
        T [s].
    v_range : (float, float)
        Lowest and highest v_d [m/s]: the paper's line q = 1/T runs over their densities 1/(T v_d).
    """
    T = float(time_headway)
    fig = _figure(9.0, 5.0)
    ax = fig.add_subplot()
    ax.set_title(title or "Flow against density at SUMO's detectors")
    ax.set_xlabel("density k [veh/km]")
    ax.set_ylabel("flow q [veh/h]")
    q_paper = 3600.0 / T
    k_line = sorted(1000.0 / (T * np.asarray(v_range, dtype=float)))
    ax.plot(k_line, [q_paper, q_paper], color="0.3", lw=1.5, ls="--", zorder=1,
            label=f"paper: q = 1/T = {q_paper:.0f} veh/h for v_d from {min(v_range):g} to {max(v_range):g} m/s")
    xs, ys = [k_line[0], k_line[1]], [q_paper]
    iv_x, iv_y, said = _intervals_in_windows(verdicts, intervals)
    if iv_x:
        ax.plot(iv_x, iv_y, ".", ms=3, color="0.55", alpha=0.5, zorder=2,
                label=f"SUMO's own readings{said} while the platoon passed each detector")
    ok = verdicts["density"].notna() & verdicts["flow"].notna()
    ax.plot(verdicts.loc[ok, "gamma_density"], verdicts.loc[ok, "gamma_flow"], "+", ms=11, mew=1.6,
            color=PALETTE["black"], zorder=4,
            label="Gamma* at the detector (exact passage headway), dotted to its reading")
    xs += list(verdicts.loc[ok, "gamma_density"]) + list(verdicts.loc[ok, "density"])
    ys += list(verdicts.loc[ok, "gamma_flow"]) + list(verdicts.loc[ok, "flow"])
    for r in verdicts[ok].itertuples():
        ax.plot([r.density, r.gamma_density], [r.flow, r.gamma_flow], ":", lw=0.9, color="0.35", zorder=3)
    for r in verdicts[ok].itertuples():
        colour = VERDICT_COLOURS.get(r.state, PALETTE["grey"])
        marker = "o" if r.kind == "E1" else "s"
        filled = r.state != passage.NOT_REACHED
        ax.plot(r.density, r.flow, marker, ms=9, mew=1.8, color=colour, mfc=colour if filled else "white",
                alpha=0.9, zorder=5)
        if r.state == passage.FAILS:
            ax.plot(r.density, r.flow, "x", ms=15, mew=2.2, color=PALETTE["vermillion"], zorder=6)
    y_all = ys + iv_y
    lo, hi = _robust_limits(np.asarray(iv_y, dtype=float), ys, quantile=0.01, pad=0.12)
    ax.set_ylim(lo, hi + 0.1 * (hi - lo))
    xlo, xhi = _robust_limits(np.asarray(iv_x, dtype=float), xs, quantile=0.01, pad=0.1)
    ax.set_xlim(xlo, xhi)
    _outside_note(ax, np.asarray(y_all, dtype=float), *ax.get_ylim(), "readings")
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    fig.legend(handles=handles + _marker_legend(set(verdicts["state"])), loc="outside lower center", ncol=2,
               fontsize=8, frameon=False)
    sub = verdicts[ok]
    place_labels(ax, sub[["density", "flow"]].to_numpy(float), list(sub["detector"].astype(str)),
                 avoid=sub[["gamma_density", "gamma_flow"]].to_numpy(float))
    return fig


# --- compare folders --------------------------------------------------------------------------
def models_speed_figure(last_by_model: dict, profile: pd.DataFrame, title: str | None = None):
    """The last vehicle's speed against route position under each model, over v_d(x).

    ``last_by_model`` maps a model name to its last vehicle's trajectory (``x``, ``speed``, ``time``).
    """
    kx, kv = profile["x"].to_numpy(float), profile["v_desired"].to_numpy(float)
    fig = _figure(9.0, 4.6)
    ax = fig.add_subplot()
    ax.set_title(title or "The last vehicle's speed against position, every model")
    ax.set_xlabel("route position x [m]")
    ax.set_ylabel("speed [m/s]")
    _shade_profile(ax, profile)
    frames = [d for d in last_by_model.values() if len(d)]
    lo = min(float(d["x"].min()) for d in frames) if frames else float(kx.min())
    hi = max(float(d["x"].max()) for d in frames) if frames else float(kx.max())
    gx = np.union1d(np.linspace(lo, hi, 400), kx[(kx > lo) & (kx < hi)])
    ax.plot(gx, passage.desired_speed(gx, kx, kv), color="0.6", lw=5, alpha=0.6, zorder=1, label="v_d(x), desired")
    colours = [PALETTE[c] for c in ("blue", "orange", "green", "vermillion", "purple", "sky", "black", "yellow")]
    styles = ["-", "--", "-.", ":"]
    for j, (model, d) in enumerate(last_by_model.items()):
        if len(d) == 0:
            continue
        d = d.sort_values("time") if "time" in d.columns else d
        ax.plot(d["x"], d["speed"], color=colours[j % len(colours)], ls=styles[(j // len(colours)) % 4] if j else "-",
                lw=1.8 if j == 0 else 1.1, label=model, zorder=3 if j == 0 else 2)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8, frameon=False)
    return fig


def models_flow_density_figure(verdicts_by_model: dict, time_headway: float, v_range: tuple[float, float],
                               title: str | None = None):
    """Every model's detector readings in one flow-density diagram, over the paper's q = 1/T.

    ``verdicts_by_model`` maps a model to its verdict table (as for :func:`flow_density_figure`).
    """
    from matplotlib.lines import Line2D

    T = float(time_headway)
    fig = _figure(9.0, 4.8)
    ax = fig.add_subplot()
    ax.set_title(title or "Flow against density at the detectors, every model")
    ax.set_xlabel("density k [veh/km]")
    ax.set_ylabel("flow q [veh/h]")
    q_paper = 3600.0 / T
    k_line = sorted(1000.0 / (T * np.asarray(v_range, dtype=float)))
    ax.plot(k_line, [q_paper, q_paper], color="0.3", lw=1.5, ls="--", label=f"paper: q = 1/T = {q_paper:.0f} veh/h")
    colours = [PALETTE[c] for c in ("blue", "orange", "green", "vermillion", "purple", "sky", "black", "yellow")]
    xs, ys = list(k_line), [q_paper]
    for j, (model, v) in enumerate(verdicts_by_model.items()):
        ok = v["density"].notna() & v["flow"].notna()
        c = colours[j % len(colours)]
        for r in v[ok].itertuples():
            hollow = getattr(r, "state", None) == passage.NOT_REACHED
            ax.plot(r.density, r.flow, "o" if r.kind == "E1" else "s", ms=7, color=c, mfc="white" if hollow else c,
                    alpha=0.85, zorder=4)
        ax.plot([], [], "o", color=c, label=model)
        xs += list(v.loc[ok, "density"])
        ys += list(v.loc[ok, "flow"])
    ax.set_ylim(*_robust_limits([], ys, pad=0.1))
    ax.set_xlim(*_robust_limits([], xs, pad=0.08))
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], ls="", marker="o", color="0.3", label="loop (E1)"),
                Line2D([], [], ls="", marker="s", color="0.3", label="area detector (E2)"),
                Line2D([], [], ls="", marker="o", color="0.3", mfc="white", label="hollow: not passed completely")]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
    return fig

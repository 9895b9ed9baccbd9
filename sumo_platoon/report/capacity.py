"""A capacity study's page and main figure: ``capacity.html`` and ``capacity.png`` of a study folder.

The main figure is the queue discharge (the HCM's work-zone capacity)
against the share of automated vehicles, one curve per controller with its
confidence band, and the published anchors drawn on it
(:data:`ANCHORS`, docs/capacity.md).  The second (``capacity-margin.png``) is
the queue discharge against a safety margin (:data:`MARGIN`), a marker per
controller and share.  The page holds the table of points, the
figures of the other measures and what the study cost.  It reads the folder
through :mod:`sumo_platoon.io.run_folder` and is self-contained (PNG data URIs,
inline CSS).
"""
from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from ..io import run_folder as rf
from ..io.files import write_bytes, write_text
from .figures import PALETTE, _figure
from .page import _e, _figure_html, _num, standalone_page
from .plot import png_bytes

PAGE_FILE, FIGURE_FILE, MARGIN_FILE = "capacity.html", "capacity.png", "capacity-margin.png"
POINTS, CASES, STUDY = "capacity.csv", "cases.csv", "study.json"

#: Published anchors [veh/h/lane] (docs/capacity.md cites each).
ANCHORS = {
    # HCM 2010, Exhibit 10-14: a short-term work zone, by (lanes before, lanes open)
    "hcm": {(2, 1): 1400.0, (3, 2): 1450.0},
    # Bham & Khazraee 2011 (Missouri queue discharge) to Dixon et al. 1996 (urban, heavy work, 2 to 1)
    "field": (1072.0, 1500.0),
    # Liu et al. 2018, TR-C 95: CACC lane capacity at market shares 0, 0.5 and 1 (open motorway)
    "liu": ((0.0, 1949.0), (0.5, 2255.0), (1.0, 3793.0)),
}
#: What each measure of the table is, with its unit.
MEASURE_NAMES = {
    "discharge_vphpl": ("queue discharge (capacity)", "veh/h/lane"),
    "breakdown_vphpl": ("breakdown flow", "veh/h/lane"),
    "peak_flow_vphpl": ("peak flow past the closure", "veh/h/lane"),
    "travel_time_s": ("travel time", "s"),
    "delay_s": ("delay", "s"),
    "max_queue_m": ("largest queue", "m"),
    "min_ttc_s": ("smallest TTC", "s"),
    "conflicts": ("conflicts, TTC below the threshold", ""),
    "fuel_g_per_vkm": ("fuel", "g/veh-km"),
    "co2_g_per_vkm": ("CO2", "g/veh-km"),
    # the safety measures of the vehicles the controller drives (docs/safety.md)
    "share_time_gap_below_0_8": ("vehicle-time with a time gap below 0.8 s (ISO 15622)", "share"),
    "share_time_gap_below_0_5": ("vehicle-time with a time gap below 0.5 s", "share"),
    "share_ttc_below": ("vehicle-time with TTC below the threshold", "share"),
    "ttc_p1_s": ("TTC, 1st percentile of closing vehicle-steps", "s"),
    "drac_max_mps2": ("largest DRAC", "m/s^2"),
    "share_rss_violation": ("vehicle-time closer than RSS's safe distance", "share"),
    "rss_margin_min_m": ("smallest margin to RSS's safe distance", "m"),
}
#: The second figure's margin: what each controller's capacity costs in it.
MARGIN = "share_time_gap_below_0_8"


def hcm_anchor(closure: dict | None) -> float | None:
    """The HCM's capacity of the study's lane drop (None for one the exhibit does not list)."""
    if not closure:
        return None
    return ANCHORS["hcm"].get((int(closure.get("lanes_before", 0)), int(closure.get("lanes_in", 0))))


#: Each controller's colour, the same on every study's figures.
CONTROLLER_COLOURS = {"human": PALETTE["blue"], "cacc": PALETTE["orange"], "acc": PALETTE["green"],
                      "paper": PALETTE["vermillion"]}
#: The colours of the other controllers (a user's law, SUMO's IDM, ...), in the study's order: none of the
#: controllers' above, nor the anchors' (pink is the paper's 1/T, black the HCM and Liu et al.).
OTHER_COLOURS = [PALETTE[c] for c in ("sky", "yellow", "grey")]


def _colour(name: str, others: list) -> str:
    """A controller's colour; ``others``: the study's controllers without a colour of their own, in order."""
    if name in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[name]
    return OTHER_COLOURS[others.index(name) % len(OTHER_COLOURS)]


def _others(points: pd.DataFrame) -> list:
    return [n for n in dict.fromkeys(points["controller"]) if n not in CONTROLLER_COLOURS]


def _curves(ax, points: pd.DataFrame, measure: str) -> None:
    others = _others(points)
    for name, rows in points.groupby("controller", sort=False):
        rows = rows.sort_values("share")
        colour = _colour(name, others)
        if len(rows) == 1:   # the human drivers: share 0 only, a level across the shares
            r = rows.iloc[0]
            ax.axhline(r[measure], color=colour, lw=1.6, ls="--", label=f"{name} (share 0)")
            if math.isfinite(r[f"{measure}_low"]):
                ax.axhspan(r[f"{measure}_low"], r[f"{measure}_high"], color=colour, alpha=0.15, lw=0)
            continue
        ax.plot(rows["share"], rows[measure], "o-", color=colour, lw=1.6, ms=4, label=name)
        ax.fill_between(rows["share"], rows[f"{measure}_low"], rows[f"{measure}_high"], color=colour, alpha=0.2,
                        lw=0)


def _unqueued(ax, points: pd.DataFrame) -> None:
    """Open markers at the peak flow where no seed formed a queue: the closure carried the demand, so its
    capacity is at least that (no discharge to measure)."""
    if "peak_flow_vphpl" not in points or "queued_seeds" not in points:
        return
    labelled, others = False, _others(points)
    for name, rows in points.groupby("controller", sort=False):
        free = rows[(rows["queued_seeds"] == 0) & rows["peak_flow_vphpl"].notna()]
        if free.empty:
            continue
        ax.plot(free["share"], free["peak_flow_vphpl"], "^", mfc="none", mew=1.5,
                color=_colour(name, others), ms=8,
                label=None if labelled else "no queue formed: peak flow (capacity at least this)")
        labelled = True


def capacity_figure(points: pd.DataFrame, closure: dict | None = None, time_headway: float | None = None):
    """Queue discharge against share, a band per controller, with the anchors."""
    fig = _figure(7.6, 4.8)
    ax = fig.add_subplot()
    lo, hi = ANCHORS["field"]
    ax.axhspan(lo, hi, color=PALETTE["grey"], alpha=0.18, lw=0, label=f"field range {lo:,.0f}-{hi:,.0f}")
    hcm = hcm_anchor(closure)
    if hcm is not None:
        ax.axhline(hcm, color=PALETTE["black"], ls=":", lw=1.4, label=f"HCM 2010: {hcm:,.0f}")
    liu = ANCHORS["liu"]
    ax.plot([s for s, _ in liu], [q for _, q in liu], "x", color=PALETTE["black"], ms=8, mew=2,
            label="Liu et al. 2018 (CACC, open motorway)")
    if time_headway:
        ax.axhline(3600.0 / time_headway, color=PALETTE["pink"], ls="-.", lw=1.2,
                   label=f"the paper's 1/T (T = {time_headway:g} s)")
    _curves(ax, points, "discharge_vphpl")
    _unqueued(ax, points)
    ax.set_xlim(-0.03, 1.03)
    ax.set_xlabel("share of vehicles the controller drives")
    ax.set_ylabel("queue discharge [veh/h/lane]")
    ax.set_title("Work-zone capacity (mean queue discharge) against share")
    ax.legend(fontsize=7.5, loc="upper left", ncols=2)
    ax.grid(alpha=0.3)
    return fig


def margin_figure(points: pd.DataFrame, margin: str = MARGIN):
    """Queue discharge against a safety margin (default the share of vehicle-time below 0.8 s), one marker per
    controller and share with both intervals: what each controller's capacity costs in margin.

    Share 0 is the same cases for every controller (the human drivers): one marker, where every curve starts.
    """
    name, unit = MEASURE_NAMES[margin]
    fig = _figure(7.6, 4.6)
    ax = fig.add_subplot()
    others = _others(points)
    points = points.dropna(subset=[margin, "discharge_vphpl"])
    for controller, rows in points.groupby("controller", sort=False):
        if controller == "human":
            continue
        rows = rows.sort_values("share")
        colour = _colour(controller, others)
        ax.plot(rows[margin], rows["discharge_vphpl"], "-", lw=1.0, color=colour)
        above = rows[rows["share"] > 0]
        ax.errorbar(above[margin], above["discharge_vphpl"], xerr=_spread(above, margin, unit == "share"),
                    yerr=_spread(above, "discharge_vphpl"), fmt="o", ms=5, lw=1.0, capsize=2, color=colour,
                    label=controller)
        for share, xi, yi in zip(above["share"], above[margin], above["discharge_vphpl"]):
            ax.annotate(f"{share:g}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7,
                        color=colour)
    zero = points[points["share"] == 0].head(1)
    if not zero.empty:
        ax.errorbar(zero[margin], zero["discharge_vphpl"], xerr=_spread(zero, margin, unit == "share"),
                    yerr=_spread(zero, "discharge_vphpl"), fmt="s", ms=7, lw=1.0, capsize=2,
                    color=CONTROLLER_COLOURS["human"], label="human drivers (share 0)")
    ax.set_xlabel(f"{name} [{unit}]" if unit else name)
    ax.set_ylabel("queue discharge [veh/h/lane]")
    ax.set_title("Capacity against margin (labels: the share of vehicles the controller drives)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    return fig


def _spread(rows: pd.DataFrame, measure: str, share: bool = False):
    """The interval of each point as errorbar's (below, above), 0 where a point has none; a ``share`` stays in
    [0, 1]."""
    if f"{measure}_low" not in rows or f"{measure}_high" not in rows:
        return None
    mid = rows[measure].to_numpy(float)
    lo, hi = rows[f"{measure}_low"].to_numpy(float), rows[f"{measure}_high"].to_numpy(float)
    if share:
        lo, hi = lo.clip(0.0, 1.0), hi.clip(0.0, 1.0)
    return [pd.Series(mid - lo).fillna(0.0).clip(lower=0.0).to_numpy(),
            pd.Series(hi - mid).fillna(0.0).clip(lower=0.0).to_numpy()]


def measure_figure(points: pd.DataFrame, measure: str):
    """One measure against share, a band per controller."""
    name, unit = MEASURE_NAMES[measure]
    fig = _figure(4.6, 3.1)
    ax = fig.add_subplot()
    _curves(ax, points, measure)
    ax.set_xlabel("share")
    ax.set_ylabel(f"{name} [{unit}]" if unit else name)
    ax.set_title(name, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _cell(row, m: str) -> str:
    lo, hi = row.get(f"{m}_low"), row.get(f"{m}_high")
    band = f" <small>[{_num(lo, '.4g')}, {_num(hi, '.4g')}]</small>" if pd.notna(lo) else ""
    return f"<td class=num>{_num(row.get(m), '.4g')}{band}</td>"


def points_table(points: pd.DataFrame) -> str:
    """The table of points as HTML: mean [interval] of every measure."""
    measures = [m for m in MEASURE_NAMES if m in points.columns]
    head = "".join(f"<th>{_e(MEASURE_NAMES[m][0])}<br><small>{_e(MEASURE_NAMES[m][1])}</small></th>"
                   for m in measures)
    rows = "".join(f"<tr><td>{_e(r['controller'])}</td><td class=num>{r['share']:.2f}</td>"
                   f"<td class=num>{int(r['seeds'])}</td>" + "".join(_cell(r, m) for m in measures) + "</tr>"
                   for _, r in points.iterrows())
    return (f'<div class=scroll><table class=wide><thead><tr><th>controller</th><th>share</th><th>seeds</th>{head}'
            f"</tr></thead><tbody>{rows}</tbody></table></div>")


def _png(fig, dpi: int = 110) -> tuple[bytes, int, int]:
    w, h = (fig.get_size_inches() * dpi).round().astype(int)
    return png_bytes(fig, dpi), int(w), int(h)


def _cost(study: dict) -> str:
    rows = [("cases", study.get("cases")), ("done", study.get("done")), ("failed", study.get("failed")),
            ("kept from an earlier run", study.get("skipped")), ("workers", study.get("workers")),
            ("wall time [s]", _num(study.get("wall_s"), ".1f")), ("CPU time of the cases [s]",
                                                                  _num(study.get("cpu_s"), ".1f")),
            ("efficiency: CPU / (workers x wall)", _num(study.get("efficiency"), ".2f"))]
    return "<table class=kv><tbody>" + "".join(f"<tr><td>{_e(k)}</td><td class=num>{_e(v)}</td></tr>"
                                               for k, v in rows) + "</tbody></table>"


def write_capacity_page(folder) -> Path:
    """Write ``capacity.html``, ``capacity.png`` and (with the safety measures) ``capacity-margin.png`` into a
    study folder; the page's path."""
    d = Path(folder)
    points, study = rf.read_table(d, POINTS), rf.read_json(d, STUDY)
    main = capacity_figure(points, study.get("closure"), study.get("paper_time_headway"))
    png, w, h = _png(main, 130)
    write_bytes(d / FIGURE_FILE, png)
    parts = [_figure_html(png, "queue discharge against share",
                          "Mean queue discharge over the seeds, with its confidence band; grey: the field range; "
                          "dotted: the HCM's capacity; crosses: Liu et al.'s CACC capacities.", w, h)]
    if MARGIN in points.columns and points[MARGIN].notna().any():
        png2, w2, h2 = _png(margin_figure(points), 130)
        write_bytes(d / MARGIN_FILE, png2)
        parts.append(_figure_html(png2, "queue discharge against the share of vehicle-time below 0.8 s",
                                  "Each marker: a controller at a share (its label), the mean over the seeds with "
                                  "both intervals. Right and up: capacity bought with margin.", w2, h2))
    others = "".join(_figure_html(*_swap(_png(measure_figure(points, m)), MEASURE_NAMES[m][0]))
                     for m in MEASURE_NAMES if m != "discharge_vphpl" and m in points.columns
                     and points[m].notna().any())
    closure = study.get("closure") or {}
    title = f"Capacity study: {closure.get('lanes_before', '?')} to {closure.get('lanes_in', '?')} lanes"
    body = (f"<h1>{_e(title)}</h1><p class=sub>{_e(study.get('study_file', ''))}</p>"
            f"<h2>Capacity against share</h2>{''.join(parts)}<h2>Every measure</h2>{points_table(points)}"
            f"<div class=grid>{others}</div><h2>The runs</h2>{_cost(study)}"
            "<footer>sumo-platoon capacity: definitions in docs/capacity.md</footer>")
    write_text(d / PAGE_FILE, standalone_page(title, body))
    return d / PAGE_FILE


def _swap(png_w_h, alt: str):
    png, w, h = png_w_h
    return png, alt, "", w, h

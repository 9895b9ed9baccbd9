"""The battery's page (``battery.html``) and its figures (``battery_<case>.png``), from a battery folder's files.

A figure per case: one panel per controller with the bumper gap of every tested vehicle to what is ahead of it
against time (the speeds, for the sinusoid), the verdict and margin in its title, a cross where a tested
vehicle first touched another.  The page holds the table of verdicts, each test's source and criterion, and
the figures, as one self-contained file (the report's style, :mod:`.page`).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..io.files import write_bytes, write_text
from ..io.trajectories import read_trajectories
from .figures import PALETTE, _figure
from .page import _e, _figure_html, standalone_page
from .plot import png_bytes

PAGE_FILE, TABLE_FILE, STATE_FILE = "battery.html", "battery.csv", "battery.json"
_VERDICT_CLASS = {"pass": "holds", "fail": "fails", "n/a": "nodata", "error": "notmet"}


def read_battery_table(folder) -> pd.DataFrame:
    """``battery.csv`` as written: only an empty cell is a missing value (a verdict "n/a" stays a verdict)."""
    return pd.read_csv(Path(folder) / TABLE_FILE, keep_default_na=False, na_values=[""])


def figure_file(case: str) -> str:
    return f"battery_{case}.png"


def ahead_gaps(run_dir: Path, traj: pd.DataFrame) -> pd.DataFrame:
    """Each tested vehicle's bumper gap [m] to what is ahead of it on its lane, per step: the member ahead
    (the trajectories' gap), and for the first the nearest scripted car ahead on its lane (``scripted.csv``)."""
    out = traj[["time", "index", "gap"]].copy()
    path = run_dir / "scripted.csv"
    if not path.is_file():
        return out
    scripted = pd.read_csv(path)
    if scripted.empty:
        return out
    first = traj[traj["index"] == traj["index"].min()][["time", "x", "lane"]]
    length = json.loads((run_dir / "scenario.json").read_text(encoding="utf-8"))
    lengths = {v.get("id") or f"scripted.{j + 1}": v.get("length", 5.0) for j, v in
               enumerate(length.get("scripted") or [])}
    scripted["rear"] = scripted["x"] - scripted["vehicle"].map(lengths).fillna(5.0)
    both = first.merge(scripted, on="time", suffixes=("", "_s"))
    same = both[(both["lane_s"] == both["lane"]) & (both["x_s"] > both["x"])]
    gap = (same["rear"] - same["x"]).groupby(same["time"]).min()
    lead = out["index"] == traj["index"].min()
    out.loc[lead, "gap"] = out.loc[lead, "time"].map(gap).to_numpy()
    return out


def case_figure(case: str, details: dict, rows: pd.DataFrame, root: Path):
    """One panel per controller of one case (``details``: its entry of ``battery.json``'s ``case_details``)."""
    n = len(rows)
    cols = min(4, max(n, 1))
    fig = _figure(3.2 * cols, 2.5 * math.ceil(max(n, 1) / cols) + 0.3)
    fig.suptitle(f"{details['test']}: {case}", fontsize=10)
    for k, (_, r) in enumerate(rows.iterrows()):
        ax = fig.add_subplot(math.ceil(n / cols), cols, k + 1)
        _panel(ax, details["speeds"], r, root / "runs" / r["controller"] / case)
    return fig


def _panel(ax, speeds: bool, r, run_dir: Path) -> None:
    verdict = r["verdict"]
    margin = "" if not np.isfinite(r["margin"]) else f" {r['margin']:+.2f} {r['unit'] or ''}".rstrip()
    colour = {"pass": PALETTE["blue"], "fail": PALETTE["vermillion"]}.get(verdict, "0.4")
    ax.set_title(f"{r['controller']}: {verdict}{margin}", fontsize=8.5, color=colour)
    ax.tick_params(labelsize=7)
    ax.set_xlabel("time [s]", fontsize=7.5)
    if verdict in ("n/a", "error") or not (run_dir / "summary.json").is_file():
        ax.text(0.5, 0.5, "not run" if verdict == "n/a" else "no run", transform=ax.transAxes, ha="center",
                fontsize=8, color="0.4")
        return
    traj = read_trajectories(run_dir, columns=["time", "index", "x", "speed", "gap", "lane"])
    if speeds:
        column, label, data = "speed", "speed [m/s]", traj
    else:
        column, label, data = "gap", "bumper gap ahead [m]", ahead_gaps(run_dir, traj)
    ax.set_ylabel(label, fontsize=7.5)
    # only the vehicles with a value (the leader has no gap ahead); viridis up to 0.8, its yellow end is pale on white
    vehicles = sorted(data.loc[data[column].notna(), "index"].unique())
    cmap = _cmap()
    for j, v in enumerate(vehicles):
        d = data[data["index"] == v]
        ax.plot(d["time"], d[column], lw=0.8, color=cmap(0.8 * j / max(len(vehicles) - 1, 1)))
    if column == "gap":   # below -2 m the cars are inside each other: only the contact counts, not how deep
        ax.axhline(0.0, color="0.3", lw=0.6)
        top = float(np.nanmax(data["gap"])) if data["gap"].notna().any() else 1.0
        ax.set_ylim(-2.0, max(top * 1.05, 1.0))
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    hit = next((e for e in summary.get("collision_events") or () if str(e.get("collider", "")).startswith("platoon.")
                or str(e.get("victim", "")).startswith("platoon.")), None)
    if hit is not None:
        ax.plot([hit["time"]], [0.0 if column == "gap" else hit.get("collider_speed", 0.0)], "x",
                color=PALETTE["vermillion"], ms=8, mew=2)


def _cmap():
    import matplotlib

    return matplotlib.colormaps["viridis"]


def _matrix_html(table: pd.DataFrame, controllers: list[str], cases: list[str]) -> str:
    head = "".join(f"<th>{_e(c)}</th>" for c in controllers)
    body = []
    for case in cases:
        cells = []
        for ctl in controllers:
            r = table[(table["case"] == case) & (table["controller"] == ctl)]
            if not len(r):
                cells.append("<td>-</td>")
                continue
            r = r.iloc[0]
            margin = "" if not np.isfinite(r["margin"]) else f"<br>{r['margin']:+.2f} {_e(r['unit'] or '')}"
            tip = _e(r["why"]) if isinstance(r["why"], str) else ""
            cells.append(f'<td class=num title="{tip}"><span class="v v-{_VERDICT_CLASS.get(r["verdict"], "nodata")}">'
                         f'{_e(r["verdict"])}</span>{margin}</td>')
        body.append(f'<tr><td><a href="#{_e(case)}">{_e(case)}</a></td>{"".join(cells)}</tr>')
    return (f"<div class=scroll><table class=wide><thead><tr><th>case</th>{head}</tr></thead>"
            f"<tbody>{''.join(body)}</tbody></table></div>")


def _why_html(table: pd.DataFrame, case: str) -> str:
    rows = table[(table["case"] == case) & table["why"].apply(lambda w: isinstance(w, str) and bool(w))]
    if rows.empty:
        return ""
    items = "".join(f"<li><b>{_e(r['controller'])}</b>: {_e(r['why'])}</li>" for _, r in rows.iterrows())
    return f"<ul>{items}</ul>"


def write_battery_page(folder) -> Path:
    """Write ``battery.html`` and a ``battery_<case>.png`` per case into a battery folder; the page's path."""
    d = Path(folder)
    table = read_battery_table(d)
    state = json.loads((d / STATE_FILE).read_text(encoding="utf-8"))
    controllers = [c["name"] for c in state["controllers"]]
    labels = {c["name"]: c["label"] for c in state["controllers"]}
    cases, details = state["cases"], state["case_details"]
    sections = []
    for case in cases:
        d_case = details[case]
        rows = table[table["case"] == case].set_index("controller").reindex(controllers).reset_index()
        rows = rows[rows["verdict"].notna()]
        fig = case_figure(case, d_case, rows, d)
        w, h = (fig.get_size_inches() * 100).round().astype(int)
        png = png_bytes(fig, 100)
        write_bytes(d / figure_file(case), png)
        notes = "".join(f"<p class=sub>{_e(n)}</p>" for n in d_case["notes"])
        sections.append(f'<h3 id="{_e(case)}">{_e(d_case["test"])}: {_e(case)}</h3>'
                        f"<p><b>Source.</b> {_e(d_case['source'])}.<br><b>Pass.</b> {_e(d_case['criterion'])}.</p>"
                        f"{notes}" + _figure_html(png, case, "bumper gap of each tested vehicle to what is ahead "
                                                  "(speeds for the sinusoid), first purple to last yellow; x: the "
                                                  "first contact", int(w), int(h)) + _why_html(table, case))
    legend = "".join(f"<tr><td>{_e(k)}</td><td>{_e(v)}</td></tr>" for k, v in labels.items())
    title = "Test battery"
    body = (f"<h1>{_e(title)}</h1><p class=sub>{len(state.get('cases', []))} cases, {len(controllers)} "
            f"controllers, {state.get('runs')} runs in {state.get('wall_s', 0):.0f} s. Margin: &gt; 0 passes; "
            "m is the smallest bumper gap, m/s minus the impact speed (or the reference's minus ours for a "
            "cut-in), no unit 1.01 - the largest amplitude ratio.</p>"
            f"<h2>Verdicts</h2>{_matrix_html(table, controllers, cases)}"
            f"<h2>Controllers</h2><table class=kv><tbody>{legend}</tbody></table>"
            f"<h2>The cases</h2>{''.join(sections)}"
            "<footer>sumo-platoon battery: sources and criteria in docs/battery.md</footer>")
    write_text(d / PAGE_FILE, standalone_page(title, body))
    return d / PAGE_FILE

"""One self-contained HTML page per run folder (or compare folder): ``report.html``.

The page holds the run's summary, the detectors' verdicts, the theorem's
table and the figures of :mod:`sumo_platoon.plots`, embedded as PNG data
URIs with inline CSS: it opens offline, without JavaScript, and can be mailed
as one file.  What a folder lacks (detectors off, no trajectories logged, a run
that stopped early) is said on the page instead of failing.

Usage: ``python -m sumo_platoon.report RUN_DIR`` (later ``sumo-platoon report RUN_DIR``).
"""
from __future__ import annotations

import argparse
import base64
import html
import importlib.util
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from . import passage, run_files
from .run_files import MissingRunFile

REPORT_FILE = "report.html"
#: Trajectory columns the figures use.
FIGURE_COLUMNS = ["time", "index", "x", "speed", "headway", "mode", "v_desired"]

#: What each verdict reason means, under the headings of docs/verdicts.md (passage.ANCHORS).
EXPLANATIONS = {
    "holds": "The measured value is within the tolerance of [detectors] (flow 1 %, density 2 % by default) of what "
             "the target curve Gamma* gives at that place: 3600/h(l) veh/h at a loop, with h(l) the exact passage "
             "headway of vehicles on Gamma*, and the mean of 1000/(h v_d) veh/km over an area detector. On flat "
             "stretches these are the paper's q = 1/T and k = 1/(T v_d).",
    "ramp-flow": "On a ramp of slope M, vehicles exactly on Gamma* pass a fixed place h = -ln(1 - M T)/M apart, "
                 "about T (1 + M T/2), not T. A platoon that enters the ramp from a flat stretch is not on Gamma* "
                 "all along it: the first followers pass at Gamma*'s headway, and vehicles further back, which "
                 "repeat the one ahead a headway later, pass at T. The measured flow of the whole platoon lies "
                 "between the two; the shorter the platoon and the steeper the ramp, the closer to Gamma*.",
    "kink": "Where the slope of v_d jumps (the ends of a ramp), Gamma* is not invariant: when a follower is still "
            "before the kink and the vehicle ahead already past it, keeping e1 = 0 changes e2, so the errors leave "
            "zero and the state slides along |e1| = |e2|. There Lemma 1's delta(t) = delta(t0) exp(-(t - t0)) does "
            "not hold (delta grows from 0 to a few tenths), and a detector within a spacing of a kink measures "
            "between Gamma*'s value and the paper's.",
    "spacing-floor": "Item 2's floor T inf v_d - (1 + T) max delta(t0) assumes that delta never grows (Lemma 1). "
                     "At the kinks of v_d it does grow; with the largest delta the run reached in place of "
                     "delta(t0), the floor is lower, and the spacing stayed above that.",
    "not-reached": "The platoon had not passed the detector completely when the run ended: no vehicle, or not "
                   "every vehicle that started behind it, crossed a loop; the last vehicle had not reached an area "
                   "detector's start. The numbers so far are shown but not judged.",
    "fails": "The measured value is outside the tolerance and the theory gives no reason for it here. For SUMO's "
             "own car-following models this is expected: they are not on the paper's target curve.",
    "hypothesis": "A hypothesis of the theorem does not hold for this scenario, so the guarantee that needs it is "
                  "not given (the run may still be fine).",
}
#: What each figure shows, under it on a run's page.
FIGURE_CAPTIONS = {
    "headway": "Vehicles {vehicles} as in the paper's Fig. 2b/3b, the last one in black.",
    "speed": "Speed over v_d(x) (the paper's Fig. 2a/3a); below, v - v_d(x) around each ramp of v_d.",
    "time_space": "Every vehicle's front bumper, coloured by its speed.",
    "branch": "Which branch of the switched law each vehicle used (the trajectories' mode column).",
    "flow_density": "Each detector's validated reading, coloured by its verdict, beside Gamma*'s prediction there.",
}
_STATE_CLASS = {passage.HOLDS: "holds", passage.PREDICTED: "predicted", passage.FAILS: "fails",
                passage.NOT_REACHED: "unreached", passage.NOT_MET: "notmet", passage.NO_DATA: "nodata"}

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:0;background:#fafafa;
color:#1a1a1a;line-height:1.45}
main{max-width:1180px;margin:0 auto;padding:18px 28px 48px;background:#fff}
h1{font-size:1.55em;margin:.2em 0 .1em}
h2{font-size:1.22em;margin:1.6em 0 .5em;border-bottom:1px solid #ddd;padding-bottom:.2em}
h3{font-size:1.05em;margin:1.2em 0 .4em}
.sub{color:#555;margin:0 0 1em}
table{border-collapse:collapse;font-size:.86em;margin:.4em 0 .8em}
th,td{border:1px solid #d9d9d9;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f0f0f0;font-weight:600}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.kv td:first-child{color:#444}
.v{display:inline-block;padding:0 6px;border-radius:3px;font-weight:600;font-size:.92em;white-space:nowrap;
border:1px solid transparent}
.v-holds{background:#d6e7f5;color:#003f66;border-color:#0072B2}
.v-predicted{background:#fbe9c4;color:#6b4500;border-color:#E69F00}
.v-fails{background:#f9d5c4;color:#7a2600;border-color:#D55E00}
.v-unreached,.v-nodata{background:#eee;color:#444;border-color:#999}
.v-notmet{background:#efd9e8;color:#5e2a4c;border-color:#CC79A7}
.reason{color:#333}
th.verdict,td.verdict{min-width:250px}
td small{color:#666}
.note{background:#fff8e1;border-left:4px solid #E69F00;padding:6px 10px;margin:.6em 0}
.bad{background:#fdece6;border-left-color:#D55E00}
.ok{background:#e8f1f8;border-left-color:#0072B2}
figure{margin:.8em 0 1.4em}figure img{max-width:100%;height:auto;display:block;border:1px solid #eee}
figcaption{font-size:.86em;color:#444;margin-top:.3em}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(520px,1fr));gap:12px}
.nowrap{white-space:nowrap}
table.wide{font-size:.78em}
.grid figure{margin:0}
details{margin:.4em 0}summary{cursor:pointer;font-weight:600}
.scroll{overflow-x:auto}
footer{color:#777;font-size:.8em;margin-top:2.5em}
dl.why dt{font-weight:600;margin-top:.6em}dl.why dd{margin:.1em 0 0 1.2em}
"""


# --- the verdicts of a run ----------------------------------------------------------------------
def _finite(v) -> bool:
    try:
        return v is not None and math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _platoon_of(layout: dict | None, name) -> dict | None:
    if not layout:
        return None
    for p in layout.get("platoons") or []:
        if str(p.get("id")) == str(name):
            return p
    return (layout.get("platoons") or [None])[0]


def verdict_table(run_dir) -> pd.DataFrame:
    """``validation.csv`` with Gamma*'s predictions and a verdict per detector.

    Columns added: ``expected`` (E1: platoon vehicles that started behind the
    loop), ``window_closed`` (E2), ``measured`` and ``unit`` of the checked
    quantity, ``gamma_pred``/``paper_pred`` and their errors ``gamma_err``/``paper_err``,
    ``gamma_flow``/``gamma_density`` (for the figures), ``state``, ``reason``, ``anchor``.

    The prediction is :func:`sumo_platoon.passage.predict_detector` on the
    platoon's initial v_d; for a run whose limits changed, or with a spacing
    policy other than the paper's, it is ``validation.csv``'s own.
    """
    table = run_files.read_validation(run_dir)
    summary = run_files.read_summary(run_dir)
    scenario = run_files.read_scenario(run_dir)     # fully resolved: every [detectors] key is there
    layout = run_files.read_layout(run_dir) if run_files.has(run_dir, run_files.LAYOUT) else None
    passages = run_files.read_passages(run_dir) if run_files.has(run_dir, run_files.PASSAGES) else None
    profile = run_files.read_profile(run_dir)
    det_cfg = scenario["detectors"]
    flow_tol = float(det_cfg["flow_tolerance"])
    dens_tol = float(det_cfg["density_tolerance"])
    # passage.py predicts for the paper's front-to-front spacing and a v_d fixed in time; otherwise validation.csv
    # has the right prediction.  (The spacing keys of [detectors] exist only in folders written before issue 11.)
    own_prediction = (run_files.has(run_dir, run_files.PROFILE_CHANGES)
                      or scenario["controller"]["spacing_policy"] != "paper"
                      or det_cfg.get("spacing_policy", "front_to_front") != "front_to_front"
                      or float(det_cfg.get("standstill_gap") or 0.0) != 0.0)
    t_end = float(summary.get("time_reached", summary.get("time_end", float("nan"))))
    user_windows = {d["id"]: d.get("window") for d in (layout or {}).get("detectors", [])}
    out = []
    for _, row in table.iterrows():
        pl = _platoon_of(layout, row.get("platoon"))
        T = float(pl["time_headway"]) if pl else float(summary.get("time_headway"))
        kx = pl["knots_x"] if pl else profile["x"].to_numpy(float)
        kv = pl["knots_v"] if pl else profile["v_desired"].to_numpy(float)
        x0 = pl["x0"] if pl else None
        ids = pl["ids"] if pl else None
        kind = str(row["kind"])
        if own_prediction:
            q, k = float(row["flow_pred"]), float(row["density_pred"])
            pred = passage.Prediction(q, k, 3600.0 / q, q, k, False, float("nan"))
        else:
            pred = passage.predict_detector(kind, float(row["x"]), float(row["x_end"]), kx, kv, T)
        window = user_windows.get(row["detector"])
        # a window given in the scenario replaces "the whole platoon": it is complete once it closed before the end
        expected = (passage.vehicles_expected(float(row["x"]), x0)
                    if kind == "E1" and x0 is not None and window is None else None)
        closed = True
        if window is not None:
            closed = float(window[1]) < t_end
        elif kind == "E2":
            if passages is not None and ids:
                last = passages[(passages["detector"] == f"{row['detector']}.begin") & (passages["vehicle"] == ids[-1])]
                closed = bool(len(last)) and float(last["enter"].iloc[0]) <= float(row["window_end"]) + 1e-6
            else:
                closed = _finite(row["window_end"]) and float(row["window_end"]) < t_end - 1e-6
        measured = float(row["flow"] if kind == "E1" else row["density"])
        gamma = pred.flow if kind == "E1" else pred.density
        paper = pred.paper_flow if kind == "E1" else pred.paper_density
        v = passage.detector_verdict(kind, measured, pred, flow_tol if kind == "E1" else dens_tol,
                                     int(row["samples"]) if _finite(row["samples"]) else 0, expected, closed, t_end)
        out.append(dict(row) | {
            "expected": expected, "window_closed": closed, "measured": measured,
            "unit": "veh/h" if kind == "E1" else "veh/km", "gamma_pred": gamma, "paper_pred": paper,
            "gamma_err": measured / gamma - 1.0 if _finite(measured) else float("nan"),
            "paper_err": measured / paper - 1.0 if _finite(measured) else float("nan"),
            "gamma_flow": pred.flow, "gamma_density": pred.density,
            "tolerance": flow_tol if kind == "E1" else dens_tol,
            "state": v.state, "reason": v.reason, "anchor": v.anchor})
    return pd.DataFrame(out)


# --- HTML pieces -------------------------------------------------------------------------------------
def _e(s) -> str:
    return html.escape(str(s), quote=True)


def _num(v, fmt: str = ".4g", unit: str = "") -> str:
    if not _finite(v):
        return "-"
    return format(float(v), fmt) + (f" {unit}" if unit else "")


def _badge(state: str) -> str:
    return f'<span class="v v-{_STATE_CLASS.get(state, "nodata")}">{_e(state)}</span>'


def _why(anchor: str) -> str:
    return f' <a href="#why-{_e(anchor)}">why</a>' if anchor else ""


def _figure_html(fig, alt: str, caption: str, dpi: int) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    w, h = (fig.get_size_inches() * dpi).round().astype(int)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    cap = f"<figcaption>{_e(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="data:image/png;base64,{data}" alt="{_e(alt)}" width="{w}" height="{h}">{cap}</figure>'


def _draw(make, alt: str, caption: str, dpi: int) -> str:
    """A figure as HTML, or a note saying why it could not be drawn."""
    if importlib.util.find_spec("matplotlib") is None:
        return '<p class="note">matplotlib is not installed: no figures (pip install -e ".[figures]").</p>'
    try:
        fig = make()
    except Exception as exc:   # a figure that cannot be drawn must not cost the rest of the page
        return f'<p class="note bad">{_e(alt)}: could not be drawn ({_e(type(exc).__name__)}: {_e(exc)}).</p>'
    return _figure_html(fig, alt, caption, dpi)


def _kv_table(rows) -> str:
    body = "".join(f"<tr><td>{_e(k)}</td><td class=num>{v}</td></tr>" for k, v in rows)
    return f'<table class="kv"><tbody>{body}</tbody></table>'


def _summary_rows(s: dict, scenario: dict) -> list[tuple[str, str]]:
    last = s.get("last_vehicle") or {}
    sim = scenario.get("simulation", {})
    return [
        ("status", _e(s.get("status", "?")) + (f" ({_e(s['cause'])})" if s.get("cause") else "")),
        ("vehicles", _e(s.get("vehicles", "-"))),
        ("time headway T", _num(s.get("time_headway"), "g", "s")),
        ("step length", _num(s.get("step_length"), "g", "s")),
        ("simulated time", f"{_num(s.get('time_reached'), '.1f', 's')} of {_num(sim.get('end'), '.1f', 's')}"),
        ("collisions (platoon)", f"{_e(s.get('collisions', '-'))} ({_e(s.get('platoon_collisions', '-'))})"),
        ("follower headway min / max", f"{_num(s.get('headway_min'), '.4f')} / {_num(s.get('headway_max'), '.4f')} s"),
        ("max |v - v_d(x)|", _num(s.get("max_speed_error"), ".4f", "m/s")),
        (f"last vehicle ({_e(last.get('index', '?'))}): max |v - v_d|",
         _num(last.get("max_speed_error"), ".4f", "m/s")),
        ("last vehicle: final headway", _num(last.get("headway_final"), ".4f", "s")),
        ("max |u|", _num(s.get("max_abs_accel"), ".3f", "m/s^2")),
        ("min gap (bumper to bumper)", _num(s.get("min_gap"), ".3f", "m")),
        ("v_d: Lipschitz constant M, lowest speed", f"{_num(s.get('profile_lipschitz'), '.4g', '1/s')}, "
                                                    f"{_num(s.get('profile_v_min'), '.4g', 'm/s')}"),
        ("trajectory rows logged", _e(s.get("trajectory_rows", "-"))),
        ("wall time", _num(s.get("wall_seconds"), ".1f", "s")),
        ("SUMO, package", f"{_e(s.get('sumo_version', '-'))}, {_e(s.get('package_version', '-'))}"),
    ]


def _validation_html(v: pd.DataFrame) -> str:
    counts = v["state"].value_counts()
    tol = {k: 100 * float(v.loc[v["kind"] == k, "tolerance"].max()) for k in ("E1", "E2") if (v["kind"] == k).any()}
    tolerances = ", ".join(f"{'flow' if k == 'E1' else 'density'} {t:g} %" for k, t in tol.items())
    said = ", ".join(f"{counts[s]} {s}" for s in (passage.HOLDS, passage.PREDICTED, passage.FAILS, passage.NOT_REACHED)
                     if s in counts)
    head = ("<tr><th>detector</th><th>x [m]</th><th>window [s]</th><th>n</th><th>measured</th>"
            "<th>Gamma* predicts</th><th>error</th><th>paper (1/T)</th><th>error</th>"
            "<th>run's own check</th><th class=verdict>verdict</th></tr>")
    body = []
    several = "platoon" in v.columns and v["platoon"].nunique() > 1
    for r in v.itertuples():
        span = f"{r.x:.0f}" if r.kind == "E1" else f"{r.x:.0f}-{r.x_end:.0f}"
        win = f"{_num(r.window_begin, '.1f')}-{_num(r.window_end, '.1f')}" if _finite(r.window_begin) else "-"
        n = f"{int(r.samples)}" + (f" of {int(r.expected)}" if _finite(r.expected) else "")
        where = f"{r.label}, {'loop: flow q' if r.kind == 'E1' else 'area: density k'}"
        name = f"{r.detector} ({r.platoon})" if several else r.detector
        own = "ok" if bool(r.passed) else "FAILED"
        body.append(
            f"<tr><td>{_e(name)}<br><small>{_e(where)}</small></td>"
            f"<td class=num>{span}</td><td class=num>{win}</td><td class=num>{_e(n)}</td>"
            f"<td class=num>{_num(r.measured, '.5g', r.unit)}</td><td class=num>{_num(r.gamma_pred, '.5g')}</td>"
            f"<td class=num>{_num(100 * r.gamma_err, '+.2f', '%')}</td><td class=num>{_num(r.paper_pred, '.5g')}</td>"
            f"<td class=num>{_num(100 * r.paper_err, '+.2f', '%')}</td><td>{own}</td>"
            f"<td class=verdict>{_badge(r.state)} <span class=reason>{_e(r.reason)}</span>{_why(r.anchor)}</td></tr>")
    return (f"<p>{len(v)} detectors: {_e(said)}. \"Run's own check\" is validation.csv's pass/fail against the "
            f"paper's 1/T and 1/(T v_d). Tolerances (from [detectors]): {_e(tolerances)}.</p>"
            f'<div class=scroll><table><thead>{head}</thead><tbody>{"".join(body)}</tbody></table></div>')


def _theorem_html(theorem: dict, has_kinks: bool) -> str:
    rows = passage.theorem_verdicts(theorem, has_kinks)
    body = "".join(f"<tr><td>{_e(q)}</td><td class=num>{_e(b)}</td><td class=num>{_e(o)}</td>"
                   f"<td>{_badge(v.state)} <span class=reason>{_e(v.reason)}</span>{_why(v.anchor)}</td></tr>"
                   for q, b, o, v in rows)
    extra = "".join(f'<p class="note">warning: {_e(w)}</p>' for w in theorem.get("warnings") or [])
    extra += "".join(f'<p class="note ok">note: {_e(n)}</p>' for n in theorem.get("notes") or [])
    return ("<table><thead><tr><th>quantity</th><th>theorem</th><th>observed</th><th>verdict</th></tr></thead>"
            f"<tbody>{body}</tbody></table>{extra}")


def _explanations_html() -> str:
    items = "".join(f'<dt id="why-{_e(a)}">{_e(passage.ANCHORS[a])}</dt><dd>{_e(EXPLANATIONS[a])}</dd>'
                    for a in passage.ANCHORS)
    return (f'<h2 id="why">What the verdicts mean</h2><dl class="why">{items}</dl>'
            "<p class=sub>The same text, with the derivations, is in docs/verdicts.md of the sumo_platoon "
            "repository.</p>")


def _page(title: str, body: str) -> str:
    from . import __version__ as version

    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1"><title>{_e(title)}</title>'
            f"<style>{CSS}</style></head><body><main>{body}"
            f"<footer>written by sumo_platoon {_e(version)} (sumo_platoon.report) from the files of the folder"
            f"</footer></main></body></html>\n")


# --- one run ---------------------------------------------------------------------------------------
class _Run:
    """What a page needs from one run folder, read once; what is missing is recorded, not raised."""

    def __init__(self, run_dir: Path):
        self.dir = Path(run_dir)
        self.summary = run_files.read_summary(self.dir)
        self.scenario = run_files.read_scenario(self.dir) if run_files.has(self.dir, run_files.SCENARIO) else {}
        self.profile = run_files.read_profile(self.dir) if run_files.has(self.dir, run_files.PROFILE) else None
        self.notes: list[tuple[str, str]] = []   # (css class, text)
        s = self.summary
        if s.get("status") == "running":
            self.notes.append(("bad", "summary.json still says \"running\": the run was killed before it could "
                                      "finish (SIGKILL or power loss); what it wrote is shown as it is."))
        elif s.get("status") not in (None, "completed"):
            self.notes.append(("bad", f"The run stopped early: status {s.get('status')}"
                                      + (f" ({s.get('cause')})" if s.get("cause") else "")
                                      + f", at t = {_num(s.get('time_reached'), '.1f', 's')} of "
                                        f"{_num(self.scenario.get('simulation', {}).get('end'), '.1f', 's')}."))
        self.traj = None
        try:
            traj = run_files.read_trajectories(self.dir, FIGURE_COLUMNS)
            if traj.empty:
                self.notes.append(("", "No trajectories were logged ([output] vehicles = [] or no steps): the "
                                       "headway, speed, time-space and branch figures need them."))
            else:
                self.traj = traj
        except (MissingRunFile, ValueError, KeyError) as exc:
            self.notes.append(("", f"No trajectories to draw ({exc}): the headway, speed, time-space and branch "
                                   "figures need them."))
        self.verdicts = None
        enabled = self.scenario.get("detectors", {}).get("enabled", True)
        if run_files.has(self.dir, run_files.VALIDATION):
            self.verdicts = verdict_table(self.dir)
            if run_files.has(self.dir, run_files.PROFILE_CHANGES):
                self.notes.append(("", "Speed limits changed during the run: the predictions are validation.csv's "
                                       "(v_d as it was when the platoon passed), not Gamma* of the initial v_d."))
            unreached = int((self.verdicts["state"] == passage.NOT_REACHED).sum())
            if unreached:
                self.notes.append(("", f"{unreached} of {len(self.verdicts)} detectors were not passed completely "
                                       f"before the run ended at {_num(s.get('time_reached'), '.1f', 's')}: "
                                       "they are reported as not reached, not as failed."))
        elif not enabled:
            self.notes.append(("", "Detectors were disabled in this run ([detectors] enabled = false): no "
                                   "validation table and no flow-density diagram."))
        else:
            self.notes.append(("", "This folder has no validation.csv: no validation table and no flow-density "
                                   "diagram."))
        self.intervals = run_files.read_intervals(self.dir) if run_files.has(self.dir, run_files.INTERVALS) else None

    @property
    def time_headway(self) -> float:
        return float(self.summary.get("time_headway") or self.scenario.get("platoon", {}).get("time_headway"))

    @property
    def has_kinks(self) -> bool:
        if self.profile is None:
            return False
        return bool(passage.kinks(self.profile["x"], self.profile["v_desired"]).size)

    def v_range(self) -> tuple[float, float]:
        v = self.profile["v_desired"] if self.profile is not None else pd.Series([float("nan")])
        return float(v.min()), float(v.max())

    def figures(self, dpi: int, short: bool = False) -> dict[str, str]:
        """The figures as HTML, by kind (see :data:`FIGURE_CAPTIONS`); a note where one cannot be drawn.

        ``short``: for a grid of models, the folder's name in each title and no captions.
        """
        from . import plots

        out = {}
        tag = f"{self.dir.name}: " if short else ""

        def cap(kind):
            if short:
                return ""
            return FIGURE_CAPTIONS[kind].format(vehicles=self.shown() if self.traj is not None else "")

        if self.traj is not None:
            out["headway"] = _draw(lambda: plots.headway_figure(self.traj, self.time_headway, self.profile,
                                                                title=f"{tag}time headway against position"),
                                   "time headway against route position", cap("headway"), dpi)
            if self.profile is not None:
                out["speed"] = _draw(lambda: plots.speed_figure(self.traj, self.profile,
                                                                title=f"{tag}speed against position"),
                                     "speed against route position", cap("speed"), dpi)
            out["time_space"] = _draw(lambda: plots.time_space_figure(self.traj, self.profile,
                                                                      title=f"{tag}time-space diagram"),
                                      "time-space diagram", cap("time_space"), dpi)
            if set(self.traj["mode"].dropna().unique()) - {"sumo"}:
                out["branch"] = _draw(lambda: plots.branch_figure(self.traj, title=f"{tag}active branch of the law"),
                                      "active branch of the law", cap("branch"), dpi)
        if self.verdicts is not None and self.profile is not None:
            out["flow_density"] = _draw(
                lambda: plots.flow_density_figure(self.verdicts, self.intervals, self.time_headway, self.v_range(),
                                                  title=f"{tag}flow against density at the detectors"),
                "flow-density diagram", cap("flow_density"), dpi)
        return out

    def shown(self) -> str:
        from . import plots

        v = [i for i in plots.shown_vehicles(self.traj["index"].unique()) if i > 1]
        return ", ".join(map(str, v)) if len(v) <= 4 else f"{v[0]}, {v[1]}, ..., {v[-1]}"

    def tables_html(self, level: int = 2) -> str:
        h = f"h{level}"
        parts = [f"<{h}>Summary</{h}>", _kv_table(_summary_rows(self.summary, self.scenario))]
        parts.append(f"<{h}>Detectors: measured against the target curve</{h}>")
        if self.verdicts is not None:
            parts.append(_validation_html(self.verdicts))
        else:
            parts.append("<p>No validation table in this folder (see above).</p>")
        parts.append(f"<{h}>The theorem's hypotheses and guarantees</{h}>")
        if self.summary.get("theorem"):
            parts.append(_theorem_html(self.summary["theorem"], self.has_kinks))
        else:
            parts.append("<p>summary.json has no theorem table.</p>")
        return "".join(parts)

    def notes_html(self) -> str:
        return "".join(f'<p class="note {c}">{_e(t)}</p>' for c, t in self.notes)


def _run_page(run_dir: Path) -> str:
    run = _Run(run_dir)
    sc_name = Path(str(run.scenario.get("_source", ""))).name if run.scenario.get("_source") else ""
    model = run.scenario.get("controller", {}).get("model", "paper")
    head = (f"<h1>Run report: {_e(run.dir.name)}</h1><p class=sub>{_e(sc_name) + ', ' if sc_name else ''}"
            f"controller {_e(model)}, {_e(run.summary.get('vehicles', '?'))} vehicles, "
            f"T = {_num(run.summary.get('time_headway'), 'g', 's')}. "
            f'<a href="#figures">figures</a> · <a href="#why">what the verdicts mean</a></p>')
    figs = run.figures(dpi=100)
    fig_html = "".join(figs.values()) if figs else "<p>No figures (see the notes at the top).</p>"
    body = head + run.notes_html() + run.tables_html() + f'<h2 id="figures">Figures</h2>{fig_html}' \
        + _explanations_html()
    return _page(f"sumo_platoon report: {run.dir.name}", body)


# --- a compare folder --------------------------------------------------------------------------------
def _column_title(name: str) -> str:
    units = [("_g_per_km", " [g/km]"), ("_veh_h", " [veh/h]"), ("_mps3", " [m/s^3]"), ("_mps2", " [m/s^2]"),
             ("_mps", " [m/s]"), ("_s", " [s]")]
    for suffix, unit in units:
        if name.endswith(suffix):
            return name[: -len(suffix)].replace("_", " ") + unit
    return name.replace("_", " ")


def _comparison_html(table: pd.DataFrame) -> str:
    cols = [c for c in table.columns if c != "wall_s"]
    head = "".join(f"<th>{_e(_column_title(c))}</th>" for c in cols)
    rows = []
    for _, r in table.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
                cells.append(f"<td class=num>{_num(v, '.4g')}</td>")
            else:
                cells.append(f"<td>{_e('' if pd.isna(v) else v)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<div class=scroll><table class=wide><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody>'
            "</table></div>")


def _compare_page(cmp_dir: Path) -> str:
    from . import plots

    table = run_files.read_comparison(cmp_dir)
    runs, missing = {}, []
    for model in table["model"].astype(str):
        d = cmp_dir / model
        try:
            runs[model] = _Run(d)
        except MissingRunFile as exc:
            missing.append(f"{model}: {exc}")
    parts = [f"<h1>Comparison report: {_e(cmp_dir.name)}</h1>"
             f"<p class=sub>{len(table)} models on the same scenario and initial state. "
             '<a href="#figures">figures</a> · <a href="#models">each model</a> · '
             '<a href="#why">what the verdicts mean</a></p>']
    parts += [f'<p class="note bad">{_e(m)}</p>' for m in missing]
    parts.append("<h2>Comparison table (comparison.csv)</h2>" + _comparison_html(table))

    with_v = {m: r.verdicts for m, r in runs.items() if r.verdicts is not None}
    if with_v:
        dets = list(dict.fromkeys(d for v in with_v.values() for d in v["detector"]))
        head = "".join(f"<th>{_e(d)}</th>" for d in dets)
        rows = []
        for m, v in with_v.items():
            by = {r.detector: r for r in v.itertuples()}
            cells = "".join(
                f'<td class=nowrap title="{_e(by[d].reason)}">{_badge(by[d].state)} '
                f'{_num(100 * by[d].gamma_err, "+.1f", "%")}</td>'
                if d in by else "<td>-</td>" for d in dets)
            rows.append(f"<tr><td>{_e(m)}</td>{cells}</tr>")
        parts.append("<h2>Detector verdicts by model</h2><p>The checked quantity's error against the target curve "
                     "Gamma* (flow at loops, density at area detectors); the reasons are in each model's section."
                     f'</p><div class=scroll><table><thead><tr><th>model</th>{head}</tr></thead>'
                     f'<tbody>{"".join(rows)}</tbody></table></div>')

    parts.append('<h2 id="figures">Figures</h2>')
    first = next(iter(runs.values()), None)
    lasts = {}
    for m, r in runs.items():
        if r.traj is not None:
            n = int(r.traj["index"].max())
            lasts[m] = r.traj[r.traj["index"] == n]
    if lasts and first is not None and first.profile is not None:
        parts.append(_draw(lambda: plots.models_speed_figure(lasts, first.profile), "last vehicle's speed, every model",
                           "Only the paper's law follows the ramp of v_d; SUMO's models follow the lane limit, a step.",
                           100))
    if with_v and first is not None and first.profile is not None:
        parts.append(_draw(lambda: plots.models_flow_density_figure(with_v, first.time_headway, first.v_range()),
                           "flow-density, every model",
                           "Each model's validated detector readings against the paper's q = 1/T.", 100))
    per_model = {m: r.figures(dpi=80, short=True) for m, r in runs.items()}
    titles = {"headway": "Time headway against position", "speed": "Speed against position",
              "time_space": "Time-space diagrams", "branch": "Active branch of the law",
              "flow_density": "Flow against density"}
    for kind, title in titles.items():
        cells = [f[kind] for f in per_model.values() if kind in f]
        if not cells:
            continue
        note = FIGURE_CAPTIONS[kind].format(vehicles="10, 20, ...")
        without = [m for m, f in per_model.items() if kind not in f and runs[m].traj is not None]
        if kind == "branch" and without:
            note += f" Not drawn for {', '.join(without)}: SUMO's own model drives there (mode sumo), not the law."
        parts.append(f"<h3>{_e(title)}, side by side</h3><p class=sub>{_e(note)}</p>"
                     f"<div class=grid>{''.join(cells)}</div>")

    parts.append('<h2 id="models">Each model</h2>')
    for m, r in runs.items():
        parts.append(f"<details><summary>{_e(m)}: {_e(r.summary.get('status', '?'))}</summary>"
                     f"{r.notes_html()}{r.tables_html(level=3)}</details>")
    parts.append(_explanations_html())
    return _page(f"sumo_platoon comparison: {cmp_dir.name}", "".join(parts))


# --- entry points ---------------------------------------------------------------------------------------
def write_report(run_dir) -> Path:
    """Write ``report.html`` into a run folder or a compare folder and return its path.

    Raises
    ------
    MissingRunFile
        When the folder holds neither ``summary.json`` (a run) nor ``comparison.csv`` (a compare).
    """
    d = Path(run_dir)
    if run_files.has(d, run_files.COMPARISON):
        text = _compare_page(d)
    elif run_files.has(d, run_files.SUMMARY):
        text = _run_page(d)
    else:
        raise MissingRunFile(d, f"{run_files.SUMMARY} (nor {run_files.COMPARISON}): not a run or compare folder")
    out = d / REPORT_FILE
    tmp = out.with_name(out.name + ".part")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    return out


def main(argv=None) -> int:
    """``report RUN_DIR``: write the folder's report.html; exit 2, one line, for a folder that is not a run."""
    ap = argparse.ArgumentParser(prog="sumo-platoon report", description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder (sumo-platoon run) or a compare folder (sumo-platoon compare)")
    args = ap.parse_args(argv)
    if not args.run.is_dir():
        print(f"error: {args.run}: no such folder", file=sys.stderr)
        return 2
    try:
        path = write_report(args.run)
    except MissingRunFile as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except json.JSONDecodeError as exc:
        print(f"error: {args.run}: a JSON file is not readable ({exc})", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""One self-contained HTML page per run folder (or compare folder): ``report.html``.

The page holds the run's summary, the detectors' verdicts (``validation.csv``),
the theorem's table and the figures of :mod:`.figures`, embedded as PNG data
URIs with inline CSS: it opens offline, without JavaScript, and can be mailed
as one file.  What a folder lacks is said on the page instead of failing.
"""
from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import verdicts
from ..analysis.safety import display_rows
from ..io import run_folder as rf
from ..io.files import write_text
from .folder import RunFolder
from .plot import compare_drawings, compare_models, figures_available, png_bytes, run_drawings

REPORT_FILE = "report.html"

#: What each verdict means, one paragraph per section of docs/verdicts.md (verdicts.SECTIONS).
EXPLANATIONS = {
    "holds": "The measured value is within the tolerance of [detectors] (flow 1 %, density 2 % by default) of what "
             "the target curve Gamma* gives at that place: 3600/h(l) veh/h at a loop, with h(l) the passage "
             "headway of vehicles on Gamma*, the mean of 1000/(h v_d) veh/km over an area detector. On flat "
             "stretches these are the paper's q = 1/T and k = 1/(T v_d). A guarantee of the theorem is met.",
    "predicted-on-a-ramp": "On a ramp of slope M vehicles on Gamma* pass a fixed place -ln(1 - M T)/M apart, about "
                           "T (1 + M T/2). A platoon that enters the ramp from a flat stretch is on Gamma* only at "
                           "its head: each later vehicle repeats the one ahead a headway later, so the tail keeps "
                           "the headway T it had upstream. The platoon's flow lies between Gamma*'s and 1/T, every "
                           "single headway too.",
    "predicted-near-a-kink": "Where the slope of v_d jumps Gamma* is not invariant: a follower before the kink and "
                             "the vehicle ahead past it cannot both keep their errors at zero. A detector within a "
                             "spacing of a kink measures between Gamma*'s value and the paper's.",
    "predicted-on-the-switching-surface": "Lemma 1 says delta_i = max(|e1_i|, |e2_i|) never grows. Its proof "
                                          "treats each branch of the law alone; when a kink of v_d or the vehicle "
                                          "ahead pushes both errors at once, the state slides along |e1| = |e2| "
                                          "with the branch alternating step by step, and there delta can grow. "
                                          "Every vehicle whose delta grew did so while switching branch.",
    "predicted-below-the-spacing-floor": "Item 2's floor T inf v_d - (1 + T) max delta(t0) assumes that delta never "
                                         "grows. With the largest delta the run reached in place of delta(t0) the "
                                         "floor is lower, and the spacing stayed above that one.",
    "fails": "The measured value is outside the tolerance and the theory gives no reason for it here. For SUMO's "
             "own car-following models this is expected: they are not on the paper's target curve.",
    "not-applicable": "Automated vehicles in traffic are a stream, not one platoon: a loop counts the demand "
                      "that reaches it, and q = 1/T holds only between the members of one platoon. A loop is "
                      "judged on its passages inside platoons when every vehicle is automated; in mixed traffic "
                      "they are shown, not judged.",
    "not-reached": "The platoon had not passed the detector completely when the run ended: not every vehicle that "
                   "started behind a loop had crossed it, the last vehicle had not reached an area detector's start, "
                   "or a given window had not closed. The numbers so far are shown, not judged.",
    "not-met": "A hypothesis of the theorem does not hold for this scenario (or the paper's law did not drive the "
               "platoon), so the guarantee that needs it is not given; the run may still be fine.",
    "no-data": "The run did not record the figure (no trajectories logged, or a summary.json from an older version).",
}
_STATE_CLASS = {verdicts.HOLDS: "holds", verdicts.PREDICTED: "predicted", verdicts.FAILS: "fails",
                verdicts.NOT_REACHED: "unreached", verdicts.NOT_MET: "notmet", verdicts.NO_DATA: "nodata"}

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


# --- HTML pieces -------------------------------------------------------------------------------------
def _e(s) -> str:
    return html.escape(str(s), quote=True)


def _finite(v) -> bool:
    try:
        return v is not None and math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _num(v, fmt: str = ".4g", unit: str = "") -> str:
    if not _finite(v):
        return "-"
    return format(float(v), fmt) + (f" {unit}" if unit else "")


def _badge(state: str) -> str:
    return f'<span class="v v-{_STATE_CLASS.get(state, "nodata")}">{_e(state)}</span>'


def _why(anchor: str) -> str:
    return f' <a href="#why-{_e(anchor)}">why</a>' if anchor else ""


def _anchor(link: str) -> str:
    """The section of a ``docs/verdicts.md#section`` link."""
    return str(link).rpartition("#")[2]


def _figure_html(png: bytes, alt: str, caption: str, width: int, height: int) -> str:
    data = base64.b64encode(png).decode("ascii")
    cap = f"<figcaption>{_e(caption)}</figcaption>" if caption else ""
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{_e(alt)}" width="{width}" height="{height}">'
            f"{cap}</figure>")


def _draw(drawing, dpi: int, caption: bool = True) -> str:
    """A figure as HTML, or a note saying why it could not be drawn."""
    try:
        fig = drawing.make()
    except Exception as exc:   # a figure that cannot be drawn must not cost the rest of the page
        return f'<p class="note bad">{_e(drawing.alt)}: could not be drawn ({_e(type(exc).__name__)}: {_e(exc)}).</p>'
    w, h = (fig.get_size_inches() * dpi).round().astype(int)
    return _figure_html(png_bytes(fig, dpi), drawing.alt, drawing.caption if caption else "", int(w), int(h))


def _no_figures() -> str:
    return '<p class="note">matplotlib is not installed: no figures (pip install -e ".[figures]").</p>'


def _kv_table(rows) -> str:
    body = "".join(f"<tr><td>{_e(k)}</td><td class=num>{v}</td></tr>" for k, v in rows)
    return f'<table class="kv"><tbody>{body}</tbody></table>'


def _summary_rows(s: dict, scenario: dict) -> list[tuple[str, str]]:
    last = s.get("last_vehicle") or {}
    end = scenario.get("simulation", {}).get("end")
    return [
        ("status", _e(s.get("status", "?")) + (f" ({_e(s['cause'])})" if s.get("cause") else "")),
        ("vehicles", _e(s.get("vehicles", "-"))),
        ("time headway T", _num(s.get("time_headway"), "g", "s")),
        ("step length", _num(s.get("step_length"), "g", "s")),
        ("simulated time", f"{_num(s.get('time_reached'), '.1f', 's')} of {_num(end, '.1f', 's')}"),
        ("collisions (pairs of vehicles SUMO reported)",
         f"{_e(s.get('collisions', '-'))} ({_e(s.get('platoon_collisions', '-'))} with a platoon vehicle)"),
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
    ] + _automation_rows(s.get("automation"))


def _automation_rows(a: dict | None) -> list[tuple[str, str]]:
    """The summary's ``automation`` figures (automated vehicles in traffic); none for other runs."""
    if not a:
        return []
    return [
        ("automated vehicles (left to SUMO's models)",
         f"{_e(a.get('vehicles', '-'))} ({_e(a.get('human_vehicles', '-'))})"),
        ("T inside platoons, a head's headway", f"{_num(a.get('time_headway'), 'g', 's')}, "
                                                f"{_num(a.get('head_headway'), 'g', 's')}"),
        ("platoons of two or more formed (largest, cap)", f"{_e(a.get('platoons_formed', '-'))} "
                                                          f"({_e(a.get('largest_platoon', '-'))}, cap "
                                                          f"{_e(a.get('max_size', '-'))})"),
        ("a platoon's median lifetime", _num(a.get("lifetime_median"), ".0f", "s")),
        ("joins / splits / cut-ins / joins the cap refused", " / ".join(_e(a.get(k, "-")) for k in
                                                                         ("joins", "splits", "cut_ins",
                                                                          "refused_joins"))),
        ("largest speed above the lane's limit", _num(a.get("max_speed_over_limit"), ".2f", "m/s")),
        ("hardest braking", _num(a.get("hardest_braking"), ".2f", "m/s^2")),
        ("vehicle-steps the safety cap / the catch-up cap lowered a command",
         f"{_e(a.get('safety_capped_steps', '-'))} / {_e(a.get('catch_up_capped_steps', '-'))}"),
    ]


def _validation_row(r, name: str) -> str:
    loop = r.kind == "E1"
    unit = "veh/h" if loop else "veh/km"
    measured, target, paper = (r.flow, r.flow_target, r.flow_pred) if loop else (r.density, r.density_target,
                                                                                  r.density_pred)
    err_t, err_p = (r.flow_target_err, r.flow_err) if loop else (r.density_target_err, r.density_err)
    span = f"{r.x:.0f}" if loop else f"{r.x:.0f}-{r.x_end:.0f}"
    win = f"{_num(r.window_begin, '.1f')}-{_num(r.window_end, '.1f')}" if _finite(r.window_begin) else "-"
    n = f"{int(r.samples)}" + (f" of {int(r.expected)}" if _finite(r.expected) else "")
    where = f"{r.label}, {'loop: flow q' if loop else 'area: density k'}"
    return (f"<tr><td>{_e(name)}<br><small>{_e(where)}</small></td><td class=num>{span}</td>"
            f"<td class=num>{win}</td><td class=num>{_e(n)}</td><td class=num>{_num(measured, '.5g', unit)}</td>"
            f"<td class=num>{_num(target, '.5g')}</td><td class=num>{_num(100 * err_t, '+.2f', '%')}</td>"
            f"<td class=num>{_num(paper, '.5g')}</td><td class=num>{_num(100 * err_p, '+.2f', '%')}</td>"
            f"<td class=verdict>{_badge(r.verdict)} <span class=reason>{_e(r.reason)}</span>"
            f"{_why(_anchor(r.docs))}</td></tr>")


def _traffic_row(r) -> str:
    # one passage inside a platoon gives no headway yet
    band = f"{r.inside_headway_min:.3f}-{r.inside_headway_max:.3f}" if _finite(r.inside_headway_min) else "-"
    return (f"<tr><td>{_e(r.detector)}<br><small>{_e(r.kind)}</small></td><td class=num>{r.x:.0f}</td>"
            f"<td class=num>{_e(int(r.vehicles))}</td><td class=num>{_num(r.flow, '.0f', 'veh/h')}</td>"
            f"<td class=num>{_num(r.density, '.2f', 'veh/km')}</td><td class=num>{_e(int(r.inside))}</td>"
            f"<td class=num>{band}</td><td class=num>{_num(r.inside_flow, '.5g', 'veh/h')}</td>"
            f"<td class=num>{_num(r.flow_pred, '.5g')}</td>"
            f"<td class=num>{_num(100 * r.inside_flow_err, '+.2f', '%')}</td>"
            f"<td class=verdict>{_badge(r.verdict)} <span class=reason>{_e(r.reason)}</span>"
            f"{_why(_anchor(r.docs))}</td></tr>")


def _traffic_validation_html(v: pd.DataFrame, scenario: dict) -> str:
    """validation.csv of automated traffic: the demand each detector counts, and the flow inside platoons."""
    counts = v["verdict"].value_counts()
    said = ", ".join(f"{counts[s]} {s}" for s in verdicts.STATES if s in counts)
    tolerance = 100 * float(scenario.get("detectors", {}).get("flow_tolerance", 0.01))
    head = ("<tr><th>detector</th><th>x [m]</th><th>vehicles</th><th>flow (the demand)</th><th>density</th>"
            "<th>passages inside platoons</th><th>their headways [s]</th><th>flow inside platoons</th>"
            "<th>paper (1/T)</th><th>error</th><th class=verdict>verdict</th></tr>")
    body = "".join(_traffic_row(r) for r in v.itertuples())
    return (f"<p>{len(v)} detectors: {_e(said)}. Automated traffic is a stream, not one platoon: a loop is judged "
            "on its passages inside platoons (a vehicle right behind the member it follows) against the paper's "
            f"1/T, with the flow tolerance of [detectors] ({tolerance:g} %).</p>"
            f'<div class=scroll><table><thead>{head}</thead><tbody>{body}</tbody></table></div>')


def _validation_html(v: pd.DataFrame, scenario: dict) -> str:
    counts = v["verdict"].value_counts()
    said = ", ".join(f"{counts[s]} {s}" for s in verdicts.STATES if s in counts)
    det = scenario.get("detectors", {})
    tolerances = (f"flow {100 * float(det.get('flow_tolerance', 0.01)):g} %, "
                  f"density {100 * float(det.get('density_tolerance', 0.02)):g} %")
    head = ("<tr><th>detector</th><th>x [m]</th><th>window [s]</th><th>n</th><th>measured</th>"
            "<th>Gamma* predicts</th><th>error</th><th>paper (1/T)</th><th>error</th>"
            "<th class=verdict>verdict</th></tr>")
    names = v["detector"].astype(str)
    if "platoon" in v.columns and v["platoon"].nunique() > 1:
        names = names + " (" + v["platoon"].astype(str) + ")"
    body = "".join(_validation_row(r, n) for r, n in zip(v.itertuples(), names))
    return (f"<p>{len(v)} detectors: {_e(said)}. Each is judged against the target curve Gamma* at its place; "
            f"the paper's 1/T and 1/(T v_d) stand beside it. Tolerances ([detectors]): {_e(tolerances)}.</p>"
            f'<div class=scroll><table><thead>{head}</thead><tbody>{"".join(body)}</tbody></table></div>')


def _theorem_html(theorem: dict) -> str:
    rows = verdicts.theorem_verdicts(theorem, theorem.get("observed") or {})
    body = "".join(f"<tr><td>{_e(q)}</td><td class=num>{_e(b)}</td><td class=num>{_e(o)}</td>"
                   f"<td>{_badge(v.state)} <span class=reason>{_e(v.reason)}</span>{_why(v.anchor)}</td></tr>"
                   for q, b, o, v in rows)
    extra = "".join(f'<p class="note">warning: {_e(w)}</p>' for w in theorem.get("warnings") or [])
    extra += "".join(f'<p class="note ok">note: {_e(n)}</p>' for n in theorem.get("notes") or [])
    return ("<table><thead><tr><th>quantity</th><th>theorem</th><th>observed</th><th>verdict</th></tr></thead>"
            f"<tbody>{body}</tbody></table>{extra}")


def _explanations_html() -> str:
    items = "".join(f'<dt id="why-{_e(a)}">{_e(h)}</dt><dd>{_e(EXPLANATIONS[a])}</dd>'
                    for a, h in verdicts.SECTIONS.items())
    return (f'<h2 id="why">What the verdicts mean</h2><dl class="why">{items}</dl>'
            f"<p class=sub>The same sections, with the derivations, are in {verdicts.DOCS} of the sumo_platoon "
            "repository.</p>")


def standalone_page(title: str, body: str) -> str:
    """A self-contained page of a study folder (a capacity study, a battery) in the report's style: ``body``
    holds its own footer."""
    return (f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>{_e(title)}</title>"
            f"<style>{CSS}</style></head><body><main>{body}</main></body></html>\n")


def _page(title: str, body: str) -> str:
    from .. import __version__ as version

    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1"><title>{_e(title)}</title>'
            f"<style>{CSS}</style></head><body><main>{body}"
            f"<footer>written by sumo_platoon {_e(version)} (sumo-platoon report) from the files of the folder"
            f"</footer></main></body></html>\n")


def _safety_html(s: dict, h: str) -> str:
    """The safety measures and each platoon's string stability (docs/safety.md); nothing for an older folder."""
    safety = s.get("safety")
    if not safety:
        return ""
    rows = [(label, _e(text)) for label, text in display_rows(safety)]
    for pid, r in (s.get("string_stability") or {}).items():
        rows.append((f"platoon {pid}: string stability (largest ratio, growth per vehicle)",
                     f"{_e(r.get('verdict'))} ({_num(r.get('max_ratio'), '.3f')}, {_num(r.get('growth_spacing'), '.3f')})"))
    return (f'<{h} id="safety">Safety</{h}><p><b>{_e(safety.get("verdict", ""))}</b></p>' + _kv_table(rows)
            + '<p class=sub>Every controlled vehicle against whatever is ahead of it; the definitions and sources '
              'are in the documentation (safety.md).</p>')


# --- one run ---------------------------------------------------------------------------------------
def _notes_html(run: RunFolder) -> str:
    return "".join(f'<p class="note {c}">{_e(t)}</p>' for c, t in run.notes)


def _tables_html(run: RunFolder, level: int = 2) -> str:
    h = f"h{level}"
    traffic = run.traffic_validation
    parts = [f"<{h}>Summary</{h}>", _kv_table(_summary_rows(run.summary, run.scenario)),
             _safety_html(run.summary, h),
             f"<{h}>Detectors: {'the flow inside platoons' if traffic else 'measured against the target curve'}</{h}>"]
    shown = _traffic_validation_html if traffic else _validation_html
    parts.append(shown(run.validation, run.scenario) if run.validation is not None
                 else "<p>No verdicts for this folder's detectors (see the notes above).</p>")
    parts.append(f"<{h}>The theorem's hypotheses and guarantees</{h}>")
    theorem = run.summary.get("theorem")
    parts.append(_theorem_html(theorem) if theorem else "<p>summary.json has no theorem table.</p>")
    return "".join(parts)


def _run_page(run_dir: Path) -> str:
    run = RunFolder(run_dir)
    source = run.scenario.get("_source")
    controller = run.scenario.get("controller", {})
    law = run.summary.get("law") or controller.get("law") or controller.get("model", "paper")
    head = (f"<h1>Run report: {_e(run.dir.name)}</h1><p class=sub>"
            f"{_e(Path(str(source)).name) + ', ' if source else ''}law {_e(law)}, "
            f"{_e(run.summary.get('vehicles', '?'))} vehicles, T = {_num(run.summary.get('time_headway'), 'g', 's')}. "
            '<a href="#figures">figures</a> · <a href="#why">what the verdicts mean</a></p>')
    if figures_available():
        figs = "".join(_draw(d, dpi=100) for d in run_drawings(run).values()) or \
            "<p>No figures (see the notes at the top).</p>"
    else:
        figs = _no_figures()
    body = head + _notes_html(run) + _tables_html(run) + f'<h2 id="figures">Figures</h2>{figs}' + _explanations_html()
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


def _verdicts_by_model_html(runs: dict[str, RunFolder]) -> str:
    checked = {m: r.validation for m, r in runs.items() if r.validation is not None}
    if not checked:
        return ""
    dets = list(dict.fromkeys(d for v in checked.values() for d in v["detector"]))
    rows = []
    for m, v in checked.items():
        by = {r.detector: r for r in v.itertuples()}

        def cell(r):
            err = r.flow_target_err if r.kind == "E1" else r.density_target_err
            return f'<td class=nowrap title="{_e(r.reason)}">{_badge(r.verdict)} {_num(100 * err, "+.1f", "%")}</td>'

        cells = "".join(cell(by[d]) if d in by else "<td>-</td>" for d in dets)
        rows.append(f"<tr><td>{_e(m)}</td>{cells}</tr>")
    head = "".join(f"<th>{_e(d)}</th>" for d in dets)
    return ("<h2>Detector verdicts by model</h2><p>The checked quantity's error against the target curve Gamma* "
            "(flow at loops, density at area detectors); each model's reasons are in its section below.</p>"
            f'<div class=scroll><table><thead><tr><th>model</th>{head}</tr></thead>'
            f'<tbody>{"".join(rows)}</tbody></table></div>')


def _side_by_side_html(runs: dict[str, RunFolder]) -> str:
    """Each model's time-space diagram in a grid; the law's branches and Lemma 1 where the law drives."""
    if not figures_available():
        return ""
    mine = {m: run_drawings(r, tag=f"{m}: ", small=True) for m, r in runs.items()}
    parts = []
    for kinds, title, note in ((("time_space",), "Time-space diagrams, side by side",
                                "Every model's vehicles (40 of them at most), coloured by speed."),
                               (("branch", "lemma_1"), "The paper's law: its branches and Lemma 1",
                                "Only where the law drives; SUMO's own models have no branches.")):
        cells = [_draw(d[k], dpi=70, caption=False) for d in mine.values() for k in kinds if k in d]
        if cells:
            parts.append(f"<h3>{_e(title)}</h3><p class=sub>{_e(note)}</p><div class=grid>{''.join(cells)}</div>")
    return "".join(parts)


def _compare_page(cmp_dir: Path) -> str:
    """One page for a compare folder: the table, the verdicts by model, every model in one figure, the models'
    time-space diagrams side by side, and each model's tables in a section that opens on a click."""
    table = rf.read_table(cmp_dir, rf.COMPARISON)
    runs, missing = {}, []
    for model in compare_models(cmp_dir):
        try:
            runs[model] = RunFolder(cmp_dir / model)
        except rf.MissingRunFile as exc:
            missing.append(f"{model}: {exc}")
    parts = [f"<h1>Comparison report: {_e(cmp_dir.name)}</h1>"
             f"<p class=sub>{len(table)} models on the same scenario and initial state. "
             '<a href="#figures">figures</a> · <a href="#models">each model</a> · '
             '<a href="#why">what the verdicts mean</a></p>']
    parts += [f'<p class="note bad">{_e(m)}</p>' for m in missing]
    parts.append("<h2>Comparison table (comparison.csv)</h2>" + _comparison_html(table))
    parts.append(_verdicts_by_model_html(runs))
    parts.append('<h2 id="figures">Figures</h2>')
    if figures_available():
        parts += [_draw(d, dpi=100) for d in compare_drawings(runs).values()]
    else:
        parts.append(_no_figures())
    parts.append(_side_by_side_html(runs))
    parts.append('<h2 id="models">Each model</h2>')
    parts += [f"<details><summary>{_e(m)}: {_e(r.summary.get('status', '?'))}</summary>{_notes_html(r)}"
              f"{_tables_html(r, level=3)}<p class=sub>This model's own page: sumo-platoon report {_e(r.dir)}</p>"
              "</details>" for m, r in runs.items()]
    parts.append(_explanations_html())
    return _page(f"sumo_platoon comparison: {cmp_dir.name}", "".join(parts))


# --- entry point ------------------------------------------------------------------------------------------
def write_report(folder) -> Path:
    """Write ``report.html`` into a run folder or a compare folder and return its path.

    Raises
    ------
    MissingRunFile
        When the folder holds neither ``summary.json`` (a run) nor ``comparison.csv`` (a compare).
    """
    d = Path(folder)
    if rf.has(d, rf.COMPARISON):
        text = _compare_page(d)
    elif rf.has(d, rf.SUMMARY):
        text = _run_page(d)
    else:
        raise rf.MissingRunFile(d, f"{rf.SUMMARY} (nor {rf.COMPARISON}): not a run or compare folder")
    out = d / REPORT_FILE
    write_text(out, text)
    return out

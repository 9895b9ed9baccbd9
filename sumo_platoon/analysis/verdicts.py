"""Verdicts that say what a miss means: for each detector and each row of the theorem table.

Pure functions.  A verdict is one of

* ``holds``: within the tolerance of the prediction (the guarantee is met);
* ``predicted``: it misses, in a way the theory predicts at this place (the reason says which way);
* ``fails``: it misses and the theory gives no reason for it here;
* ``not reached``: the platoon had not passed the detector completely when the run ended;
* ``not applicable``: the theory predicts nothing here (automated vehicles in mixed traffic: q = 1/T holds
  inside platoons only, and a loop counts the demand);

and for the theorem table also ``not met`` (a hypothesis of the theorem does not hold, so the guarantee
that needs it is not given) and ``no data`` (the run did not record the figure).  Each verdict carries a
one-line reason and the anchor of its section in ``docs/verdicts.md``.
"""
from __future__ import annotations

from typing import Mapping, NamedTuple

import numpy as np

from .passage import Prediction

HOLDS, PREDICTED, FAILS, NOT_REACHED, NOT_MET, NO_DATA = "holds", "predicted", "fails", "not reached", "not met", \
    "no data"
NOT_APPLICABLE = "not applicable"
#: Every state, in the order a table sorts them.
STATES = (HOLDS, PREDICTED, FAILS, NOT_REACHED, NOT_APPLICABLE, NOT_MET, NO_DATA)
#: The sections of docs/verdicts.md a reason links to: anchor (GitHub's slug of the heading) -> heading.
SECTIONS = {
    "holds": "Holds",
    "predicted-on-a-ramp": "Predicted on a ramp",
    "predicted-near-a-kink": "Predicted near a kink",
    "predicted-on-the-switching-surface": "Predicted on the switching surface",
    "predicted-below-the-spacing-floor": "Predicted below the spacing floor",
    "fails": "Fails",
    "not-reached": "Not reached",
    "not-applicable": "Not applicable",
    "not-met": "Not met",
    "no-data": "No data",
}
DOCS = "docs/verdicts.md"


class Verdict(NamedTuple):
    """One verdict: ``state`` (one of :data:`STATES`), a one-line ``reason``, the ``anchor`` of its docs section."""

    state: str
    reason: str
    anchor: str

    @property
    def link(self) -> str:
        """Where the reason is explained: ``docs/verdicts.md#<anchor>``."""
        return f"{DOCS}#{self.anchor}"


def worst(states) -> str:
    """One verdict for many: fails if any fails; else not reached (not applicable, if every one is) if none was
    judged; else predicted or holds."""
    s = set(states)
    if FAILS in s:
        return FAILS
    if s and s <= {NOT_APPLICABLE}:
        return NOT_APPLICABLE
    if not s & {HOLDS, PREDICTED}:
        return NOT_REACHED
    return PREDICTED if PREDICTED in s else HOLDS


# --- detectors ---------------------------------------------------------------------------------------
def _pct(err: float) -> str:
    return f"{100.0 * err:+.2f} %"


def _not_reached(kind: str, samples: int, expected: int | None, run_end: float) -> Verdict | None:
    """The verdict of a detector the platoon did not pass completely, None if it did."""
    when = f"before the run ended at {run_end:g} s"
    if kind == "E1" and samples < 2:
        who = "no platoon vehicle" if samples == 0 else "one platoon vehicle only"
        return Verdict(NOT_REACHED, f"{who} passed it {when}", "not-reached")
    if kind == "E1" and expected is not None and samples < expected:
        return Verdict(NOT_REACHED, f"{samples} of {expected} platoon vehicles passed it {when}", "not-reached")
    if kind != "E1" and samples == 0:
        return Verdict(NOT_REACHED, f"the platoon never lay wholly over it {when}", "not-reached")
    return None


def detector_verdict(kind: str, measured: float, prediction: Prediction, tolerance: float, samples: int,
                     expected: int | None, complete: bool, run_end: float, headways=None) -> Verdict:
    """Holds, predicted, fails or not reached, for one detector's checked quantity.

    Parameters
    ----------
    kind : str
        ``E1`` (the flow is checked, veh/h) or ``E2`` (the density, veh/km).
    measured : float
        The measured flow (E1) or density (E2).
    prediction : Prediction
        :func:`~sumo_platoon.analysis.passage.predict_detector` at this detector.
    tolerance : float
        Relative error that holds (``[detectors] flow_tolerance`` or ``density_tolerance``).
    samples : int
        Passages (E1) or aggregation intervals in the window (E2).
    expected : int or None
        E1: the platoon vehicles that started behind the loop (None: a window given by the user).
    complete : bool
        The platoon passed completely: E1, every expected vehicle crossed; E2, the
        last vehicle's front reached the detector's start; a given window closed
        before the run ended.
    run_end : float
        When the run ended [s], for the reason of a detector not reached.
    headways : array, optional
        E1: the platoon's passage headways at the loop [s], in platoon order.

    Notes
    -----
    Outside the tolerance of Gamma*'s value, a detector where v_d has a slope within a spacing is
    ``predicted`` when the measurement lies between Gamma*'s value and the paper's (each widened by the
    tolerance), and at a loop every single headway as well: the head of the platoon passes at Gamma*'s
    headway, the vehicles behind, which repeat the one ahead a headway later, at T.  Anything else outside
    the tolerance ``fails``.
    """
    is_loop = kind == "E1"
    unit, what = ("veh/h", "q") if is_loop else ("veh/km", "k")
    gamma = prediction.flow if is_loop else prediction.density
    paper = prediction.paper_flow if is_loop else prediction.paper_density
    early = _not_reached(kind, samples, expected, run_end)
    if early is not None:
        return early
    if not np.isfinite(measured):
        return Verdict(NOT_REACHED, f"no {what} measured in the window ({samples} samples)", "not-reached")
    if not complete:
        who = "its window had not closed" if is_loop else "the last vehicle had not reached it"
        return Verdict(NOT_REACHED, f"{who} when the run ended at {run_end:g} s", "not-reached")
    err = measured / gamma - 1.0
    differs = abs(gamma / paper - 1.0) > 1e-9
    beside = f"{_pct(measured / paper - 1.0)} from {'1/T' if is_loop else '1/(T v_d)'}" if differs else ""
    if abs(err) <= tolerance:
        return Verdict(HOLDS, f"{what} within {100 * tolerance:g} % of Gamma* ({_pct(err)}"
                              + (f"; {beside})" if beside else ")"), "holds")
    lo, hi = min(gamma, paper) * (1.0 - tolerance), max(gamma, paper) * (1.0 + tolerance)
    rates = 3600.0 / np.asarray(headways, dtype=float) if headways is not None and len(headways) else []
    if prediction.sloped and differs and lo <= measured <= hi and all(lo <= q <= hi for q in rates):
        head = f"{what} {_pct(err)} from Gamma*, {beside}"
        if np.isfinite(prediction.kink):
            return Verdict(PREDICTED, f"{head}: a kink of v_d at {prediction.kink:.0f} m lies within a spacing",
                           "predicted-near-a-kink")
        if len(rates):
            return Verdict(PREDICTED, f"{head}: on a ramp the first follower passes at Gamma*'s headway "
                                      f"({headways[0]:.4g} s; Gamma*: {3600.0 / gamma:.4g} s), the last nearer T "
                                      f"({headways[-1]:.4g} s)", "predicted-on-a-ramp")
        return Verdict(PREDICTED, f"{head}: on a ramp the head of the platoon is on Gamma*, the rest nearer the "
                                  "paper's steady state", "predicted-on-a-ramp")
    return Verdict(FAILS, f"{what} {_pct(err)} from Gamma*'s {gamma:.5g} {unit}, beyond {100 * tolerance:g} %"
                          + (f" ({beside})" if beside else ""), "fails")


# --- the theorem table ------------------------------------------------------------------------------
#: A row of the theorem table: what is compared, the theorem's figure, the run's figure, the verdict
#: (None for an observation row when no run is given).
TheoremRow = tuple[str, str, str, "Verdict | None"]


_NO_COLLISION = "that no collision happens (item 2)"


def _hypothesis(ok: bool, guarantee: str) -> Verdict:
    return (Verdict(HOLDS, "hypothesis of the theorem holds", "holds") if ok
            else Verdict(NOT_MET, f"hypothesis not met: the theorem does not promise {guarantee}", "not-met"))


def hypothesis_rows(g: Mapping) -> list[TheoremRow]:
    """The theorem's four hypotheses for a scenario (``Guarantees.as_dict()``)."""
    T, M = float(g["time_headway"]), float(g["lipschitz"])
    return [
        ("Lipschitz M [1/s] < 1/T", f"{1 / T:.4g}", f"{M:.4g}", _hypothesis(M < 1 / T, "any of its items")),
        ("inf v_d [m/s] > 0", "0", f"{g['v_inf']:.4g}", _hypothesis(g["v_inf"] > 0, _NO_COLLISION)),
        ("dist(initial state, Gamma*) <= bound (item 2)", f"{g['noncollision_bound']:.4g}", f"{g['distance']:.4g}",
         _hypothesis(g["distance"] <= g["noncollision_bound"], _NO_COLLISION)),
        ("max delta_i(t0) < (s0 + T inf v_d)/(1 + T)", f"{g['delta_bound']:.4g}", f"{g['max_delta0']:.4g}",
         _hypothesis(g["max_delta0"] < g["delta_bound"], "the spacing floor")),
    ]


def theorem_verdicts(g: Mapping, observed: Mapping | None = None) -> list[TheoremRow]:
    """The theorem table: the hypotheses, then each guarantee beside what a run observed.

    Parameters
    ----------
    g : mapping
        ``Guarantees.as_dict()`` (``summary.json``'s ``theorem``).
    observed : mapping, optional
        ``summary.json``'s ``theorem.observed``; None before a run (the guarantee rows get no verdict).
    """
    rows = hypothesis_rows(g)
    obs = None if observed is None else dict(observed)
    rows.append(_lemma_1_row(g, obs))
    rows.append(_floor_row(g, obs))
    rows.append(_control_row(g, obs))
    rows.append(_collision_row(g, obs))
    return rows


def _law_absent(obs: dict) -> Verdict | None:
    """Not met when the lemma's setting is not the run's: SUMO's own model drove, or v_d moved in time."""
    lemma = obs.get("lemma_1") or {}
    if not lemma.get("law_drives", True):
        return Verdict(NOT_MET, "the paper's law did not drive this platoon (SUMO's own model did)", "not-met")
    if lemma.get("v_d_moved"):
        return Verdict(NOT_MET, "the speed limits changed during the run: the lemma is for a v_d fixed in time",
                       "not-met")
    return None


def _lemma_1_row(g: Mapping, obs: dict | None) -> TheoremRow:
    """Lemma 1, vehicle by vehicle: delta_i never exceeds delta_i(t0) (up to one step at a kink)."""
    what = "delta_i(t) <= delta_i(t0) for every i (Lemma 1)"
    if obs is None:
        return what, "none grows", "", None
    lemma = obs.get("lemma_1")
    if lemma is None:
        reason = "no trajectories logged: delta(t) unknown" if obs.get("max_delta") is None else \
            "summary.json predates the check vehicle by vehicle: run the scenario again"
        return what, "none grows", "-", Verdict(NO_DATA, reason, "no-data")
    seen = f"{lemma['grew']} of {lemma['vehicles']} grew"
    absent = _law_absent(obs)
    if absent:
        return what, "none grows", seen, absent
    if not lemma["grew"]:
        return what, "none grows", seen, Verdict(HOLDS, f"no vehicle's delta grew by more than "
                                                        f"{lemma['tolerance']:.3g} (one step at a kink of v_d)",
                                                 "holds")
    big = lemma["largest"]
    most = f"most: vehicle {big['index']}, {big['delta0']:.3g} -> {big['delta_max']:.3g}"
    if lemma["grew_on_one_branch"]:
        return what, "none grows", seen, Verdict(FAILS, f"{lemma['grew_on_one_branch'][0]} grew on one branch of "
                                                        f"the law alone ({most})", "fails")
    return what, "none grows", seen, Verdict(PREDICTED, f"each grew while switching branch: sliding on "
                                                        f"|e1| = |e2|, outside the lemma's proof ({most})",
                                             "predicted-on-the-switching-surface")


def _unobserved(what: str, bound: str, obs: dict | None, key: str, missing: str) -> TheoremRow | None:
    """The row of a guarantee when there is no run (no verdict) or the run did not record ``key``; else None."""
    if obs is None:
        return what, bound, "", None
    if obs.get(key) is None:
        return what, bound, "-", Verdict(NO_DATA, missing, "no-data")
    return None


def _floor_row(g: Mapping, obs: dict | None) -> TheoremRow:
    """Item 2's spacing floor, and the same floor with the largest delta the run reached."""
    what = "min spacing - offset [m] >= floor (item 2)"
    floor = float(g["spacing_floor"])
    early = _unobserved(what, f"{floor:.4g}", obs, "min_spacing", "no spacing recorded")
    if early:
        return early
    s = float(obs["min_spacing"])
    if s >= floor - 1e-9:
        return what, f"{floor:.4g}", f"{s:.4g}", Verdict(HOLDS, "the fronts stayed at least the floor apart",
                                                         "holds")
    grown = obs.get("max_delta")
    # the floor T inf v_d - (1 + T) E assumes that E = max delta never grows: again with the largest delta seen
    floor_seen = floor - (1 + float(g["time_headway"])) * (float(grown) - float(g["max_delta0"])) \
        if grown is not None else float("nan")
    if np.isfinite(floor_seen) and s >= floor_seen - 1e-9:
        v = Verdict(PREDICTED, f"{floor - s:.3g} m below the floor, above {floor_seen:.4g} m, the floor with the "
                               f"largest delta seen ({float(grown):.3g})", "predicted-below-the-spacing-floor")
    else:
        v = Verdict(FAILS, f"{floor - s:.3g} m below the floor", "fails")
    return what, f"{floor:.4g}", f"{s:.4g}", v


def _control_row(g: Mapping, obs: dict | None) -> TheoremRow:
    what = "max |u| [m/s^2] <= eq. (18)/(20) (item 3)"
    bound = float(g["control_bound"])
    early = _unobserved(what, f"{bound:.4g}", obs, "max_abs_accel", "no acceleration recorded")
    if early:
        return early
    u = float(obs["max_abs_accel"])
    ok = u <= bound * (1 + 1e-9)
    return what, f"{bound:.4g}", f"{u:.4g}", (Verdict(HOLDS, "within the bound", "holds") if ok else
                                              Verdict(FAILS, f"{u / bound:.3g} times the bound", "fails"))


def _collision_row(g: Mapping, obs: dict | None) -> TheoremRow:
    what = "collisions (SUMO contacts) = 0 (item 2)"
    early = _unobserved(what, "0", obs, "collisions", "not recorded")
    if early:
        return early
    n = obs["collisions"]
    guaranteed = (g["distance"] <= g["noncollision_bound"] and g["v_inf"] > 0
                  and float(g["lipschitz"]) < 1 / float(g["time_headway"]))
    if int(n) == 0:
        v = Verdict(HOLDS, "no contact" + ("" if guaranteed else " (none was guaranteed)"), "holds")
    else:
        v = Verdict(FAILS, f"{int(n)} contacts" + (" although item 2 guarantees none" if guaranteed
                                                  else "; item 2's hypothesis is not met"), "fails")
    return what, "0", f"{int(n)}", v


def format_theorem(rows: list[TheoremRow]) -> str:
    """The theorem table as text: one line per row, the reason of a verdict other than holds below it."""
    def line(a, b, c, d):
        return f"  {a:<50} {b:>10} {c:>13}  {d}"

    out = [line("quantity", "theorem", "observed", "verdict")]
    for what, bound, seen, v in rows:
        out.append(line(what, bound, seen, v.state if v else "").rstrip())
        if v is not None and v.state != HOLDS:
            out.append(f"      {v.reason} ({v.link})")
    return "\n".join(out)

"""Verdicts of detectors and of the theorem table, and the docs sections their reasons link to (pure, no SUMO)."""
import math
import re
from pathlib import Path

import numpy as np
import pytest

from sumo_platoon.analysis import verdicts
from sumo_platoon.analysis.passage import predict_detector
from sumo_platoon.analysis.verdicts import (FAILS, HOLDS, NO_DATA, NOT_MET, NOT_REACHED, PREDICTED, detector_verdict,
                                            theorem_verdicts, worst)
from sumo_platoon.control.profile import SpeedProfile

DOCS = Path(__file__).parents[1] / "docs" / "verdicts.md"
WORKZONE = SpeedProfile(np.array([0.0, 2500.1, 3000.1, 5500.1, 6000.1, 7500.2]),
                        np.array([20.0, 20.0, 10.0, 10.0, 20.0, 20.0]))
RAMP = predict_detector(WORKZONE, 2750.1, 2750.1, 1.0)
ZONE = predict_detector(WORKZONE, 4250.1, 4250.1, 1.0)


def test_scenario_1_ramp_loop_holds_against_gamma():
    # measured 3593.90 veh/h: +0.84 % from 3563.88, -0.17 % from 3600
    v = detector_verdict("E1", 3593.9045, RAMP, 0.01, 100, 100, True, 450.0)
    assert v.state == HOLDS and v.reason == "q within 1 % of Gamma* (+0.84 %; -0.17 % from 1/T)"
    assert v.link == "docs/verdicts.md#holds"


def test_ten_vehicles_on_the_ramp_hold_where_one_over_t_failed():
    # tests/data/short.toml (the same ramp, 10 vehicles): 3563.2 veh/h, -1.02 % from 1/T
    assert detector_verdict("E1", 3563.2, RAMP, 0.01, 10, 10, True, 90.0).state == HOLDS


def test_between_gamma_and_one_over_t_is_predicted():
    # scenarios/workzone_t15.toml: T = 1.5 s, 30 -> 15 m/s over 500 m, 20 vehicles: 2371.9 veh/h,
    # +1.12 % from 3600/1.5347979 = 2345.59, -1.17 % from 2400; headways 1.5362 s first, 1.5047 s last
    fast = SpeedProfile(np.array([0.0, 2500.1, 3000.1, 5500.1]), np.array([30.0, 30.0, 15.0, 15.0]))
    p = predict_detector(fast, 2750.1, 2750.1, 1.5)
    assert p.flow == pytest.approx(3600 / 1.5347979, rel=1e-6)
    heads = np.linspace(1.5362, 1.5047, 19)
    v = detector_verdict("E1", 2371.9, p, 0.01, 20, 20, True, 300.0, heads)
    assert v.state == PREDICTED and v.anchor == "predicted-on-a-ramp"
    assert v.reason.startswith("q +1.12 % from Gamma*, -1.17 % from 1/T") and "(1.536 s; Gamma*: 1.535 s)" in v.reason
    # one headway outside the band (a car cut in) and the same mean fails
    heads[7] = 3.0
    assert detector_verdict("E1", 2371.9, p, 0.01, 20, 20, True, 300.0, heads).state == FAILS


def test_near_a_kink_the_reason_is_the_kink():
    # 5 m before the ramp: the vehicle ahead is 15 m onto it, h = 0.25 + 15 ln(20/19.7)/0.3 = 1.00557 s
    p = predict_detector(WORKZONE, 2495.1, 2495.1, 1.0)
    assert p.kink == pytest.approx(2500.1) and p.flow == pytest.approx(3600 / (0.25 + 50 * math.log(20 / 19.7)))
    # 1.07 % above Gamma*'s 3579.7, 0.5 % above 1/T: between the two
    v = detector_verdict("E1", 3618.0, p, 0.01, 100, 100, True, 450.0)
    assert v.state == PREDICTED and v.anchor == "predicted-near-a-kink" and "2500 m" in v.reason
    assert detector_verdict("E1", 3650.0, p, 0.01, 100, 100, True, 450.0).state == FAILS


def test_outside_the_band_fails():
    assert detector_verdict("E1", 3400.0, RAMP, 0.01, 100, 100, True, 450.0).state == FAILS
    v = detector_verdict("E1", 3650.0, ZONE, 0.01, 100, 100, True, 450.0)
    assert v.state == FAILS and "+1.39 %" in v.reason and v.anchor == "fails"
    # on a flat stretch Gamma* and the paper agree, so there is no band: 1.2 % off fails
    assert detector_verdict("E1", 3600 * 1.012, ZONE, 0.01, 100, 100, True, 450.0).state == FAILS


def test_detectors_not_passed_completely_are_not_reached():
    v = detector_verdict("E1", float("nan"), ZONE, 0.01, 0, 100, False, 60.0)
    assert v.state == NOT_REACHED and v.reason == "no platoon vehicle passed it before the run ended at 60 s"
    v = detector_verdict("E1", 3600.0, ZONE, 0.01, 58, 100, False, 60.0)
    assert v.state == NOT_REACHED and "58 of 100" in v.reason
    area = predict_detector(WORKZONE, 4200.1, 4300.1, 1.0)
    assert detector_verdict("E2", 100.0, area, 0.02, 54, None, False, 60.0).state == NOT_REACHED
    assert detector_verdict("E2", float("nan"), area, 0.02, 0, None, False, 60.0).state == NOT_REACHED
    assert detector_verdict("E2", 100.5, area, 0.02, 87, None, True, 450.0).state == HOLDS
    # a loop with a given window: judged once that window closed
    assert detector_verdict("E1", 3600.0, ZONE, 0.01, 4, None, True, 60.0).state == HOLDS
    assert detector_verdict("E1", 3600.0, ZONE, 0.01, 4, None, False, 60.0).state == NOT_REACHED


def test_one_verdict_for_many():
    assert worst([HOLDS, PREDICTED, NOT_REACHED]) == PREDICTED
    assert worst([HOLDS, NOT_REACHED]) == HOLDS
    assert worst([HOLDS, FAILS, PREDICTED]) == FAILS
    assert worst([NOT_REACHED, NOT_REACHED]) == NOT_REACHED


# --- the theorem table -------------------------------------------------------------------------------
SCENARIO_1 = {  # summary.json's theorem of scenarios/workzone.toml
    "time_headway": 1.0, "lipschitz": 0.02, "v_inf": 10.0, "v_sup": 20.0, "distance": 0.0,
    "noncollision_bound": 1.6666666666666667, "max_delta0": 0.0, "delta_bound": 5.0, "spacing_floor": 10.0,
    "control_bound": 40.0, "spacing_offset": 0.0, "contact_floor": 5.0, "warnings": [], "notes": []}
OBSERVED_1 = {"max_abs_accel": 0.685, "control_bound": 40.0, "min_spacing": 9.97376640129687, "spacing_floor": 10.0,
              "collisions": 0, "max_delta": 0.24918500042056024, "max_delta0": 0.0, "delta_grew": True,
              "lemma_1": {"vehicles": 100, "tolerance": 0.08, "grew": 99, "grew_on_one_branch": [], "law_drives": True,
                          "largest": {"vehicle": "platoon.98", "index": 98, "delta0": 0.0,
                                      "delta_max": 0.24918500042056024}}}


def states(rows):
    return [v.state if v else None for *_, v in rows]


def test_scenario_1_theorem_table():
    rows = theorem_verdicts(SCENARIO_1, OBSERVED_1)
    assert states(rows) == [HOLDS, HOLDS, HOLDS, HOLDS, PREDICTED, PREDICTED, HOLDS, HOLDS]
    assert rows[4][2] == "99 of 100 grew" and rows[4][3].anchor == "predicted-on-the-switching-surface"
    assert "vehicle 98, 0 -> 0.249" in rows[4][3].reason
    assert "9.502" in rows[5][3].reason    # 10 - (1 + 1) * 0.249185


def test_lemma_1_on_one_branch_fails_and_no_growth_holds():
    one = dict(OBSERVED_1, lemma_1=dict(OBSERVED_1["lemma_1"], grew_on_one_branch=["platoon.1"]))
    assert theorem_verdicts(SCENARIO_1, one)[4][3].state == FAILS
    none = dict(OBSERVED_1, lemma_1=dict(OBSERVED_1["lemma_1"], grew=0))
    assert theorem_verdicts(SCENARIO_1, none)[4][3].state == HOLDS
    sumo = dict(OBSERVED_1, lemma_1=dict(OBSERVED_1["lemma_1"], law_drives=False))
    assert theorem_verdicts(SCENARIO_1, sumo)[4][3].state == NOT_MET
    signs = dict(OBSERVED_1, lemma_1=dict(OBSERVED_1["lemma_1"], v_d_moved=True))
    assert "fixed in time" in theorem_verdicts(SCENARIO_1, signs)[4][3].reason


def test_theorem_table_without_trajectories_and_beyond_the_bound():
    th = dict(SCENARIO_1, distance=9.95, max_delta0=10.0, spacing_floor=-10.0)
    rows = theorem_verdicts(th, {"max_abs_accel": 10.0, "min_spacing": 9.97, "collisions": 0})
    assert states(rows)[2:5] == [NOT_MET, NOT_MET, NO_DATA]
    assert "none was guaranteed" in rows[-1][3].reason


def test_before_a_run_only_the_hypotheses_are_judged():
    assert states(theorem_verdicts(SCENARIO_1)) == [HOLDS] * 4 + [None] * 4
    text = verdicts.format_theorem(theorem_verdicts(SCENARIO_1, OBSERVED_1))
    assert "VIOLATED" not in text and "predicted" in text and "docs/verdicts.md#predicted-on-the-switching" in text


# --- the docs the reasons link to ----------------------------------------------------------------
def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    return re.sub(r"[^a-z0-9 _-]", "", heading.lower()).replace(" ", "-")


def test_every_reason_links_to_a_section_of_the_docs_and_of_the_page():
    from sumo_platoon.report.page import EXPLANATIONS

    headings = re.findall(r"^## (.+)$", DOCS.read_text(encoding="utf-8"), flags=re.M)
    anchors = {slug(h): h for h in headings}
    for anchor, heading in verdicts.SECTIONS.items():
        assert anchors.get(anchor) == heading, anchor
        assert EXPLANATIONS[anchor]

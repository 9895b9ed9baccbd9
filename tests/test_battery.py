"""sumo-platoon battery: a test of the battery on one controller, in real SUMO; the cases a controller cannot drive."""
from __future__ import annotations

import math

import pytest

from sumo_platoon.cli import main
from sumo_platoon.report.battery import read_battery_table, write_battery_page
from sumo_platoon.experiments.battery import (NOT_APPLICABLE, PASS, case_specs, law_controller,
                                              standard_controllers, run_battery)
from sumo_platoon.scenario import load_scenario
from sumo_platoon.scenario.battery import CASES, TESTS, case_scenario


def test_every_case_names_its_source_and_criterion_and_scripts_what_it_tests():
    assert len(TESTS) == 7 and {c.test for c in CASES} >= {"braking leader", "Euro NCAP CCRb", "sinusoidal leader",
                                                           "stop-and-go", "emergency stop", "UN R157 cut-in",
                                                           "cut-out"}
    for case in CASES:
        assert case.source and case.criterion
        raw = case_scenario(case, 1.0)
        assert "script" in raw or raw.get("scripted"), case.name
    ccrb = next(c for c in CASES if c.name == "ccrb_12m_6")
    # both at 13.89 m/s, T = 1 s: the follower 12 m behind the target's rear, not T v - L = 8.89 m
    dx = case_scenario(ccrb, 1.0)["platoon"]["perturbations"][0]["dx"]
    assert 13.89 - 5.0 - dx == 12.0
    # the standstill policy starts 2 m + T v apart, bumper to bumper: 15.89 m, moved 3.89 m closer
    assert case_scenario(ccrb, 1.0, 7.0)["platoon"]["perturbations"][0]["dx"] == pytest.approx(15.89 - 12.0)


def test_a_controller_that_sees_only_the_member_ahead_is_not_run_on_a_cut_in(tmp_path):
    compensated = next(c for c in standard_controllers() if c.name == "compensated")
    cut_in = [c for c in CASES if c.name == "r157_cut_in_30m"]
    specs, rows = case_specs(tmp_path, [compensated, law_controller("m:f")], cut_in,
                             {("r157_cut_in_30m", (1.0, 0.0)): tmp_path / "s.toml"})
    assert [r["verdict"] for r in rows] == [NOT_APPLICABLE] and "predictor" in rows[0]["why"]
    assert len(specs) == 1 and specs[0]["overrides"]["platoon.leader"] == "radar"   # a law sees the cutter by radar


def test_one_case_on_one_law_in_sumo(tmp_path):
    out = tmp_path / "battery"
    table = run_battery("sumo_platoon.control.laws:linear_acc", out, workers=1, progress=False,
                        cases=["ccrb_40m_2"])
    write_battery_page(out)
    row = table.iloc[0]
    assert (row["controller"], row["case"]) == ("linear_acc", "ccrb_40m_2")
    # the verdict is the criterion's: no contact passes, with the smallest bumper gap as the margin
    assert (row["verdict"] == PASS) == (row["collisions"] == 0)
    if row["verdict"] == PASS:
        assert row["margin"] == row["gap_min_m"] and row["unit"] == "m"
    else:
        assert row["margin"] == -row["impact_speed_mps"] < 0
    assert read_battery_table(out).shape[0] == 1 and "| ccrb_40m_2 |" in (out / "battery.md").read_text()
    assert (out / "battery.html").is_file() and (out / "battery_ccrb_40m_2.png").is_file()
    sc = load_scenario(out / "scenarios" / "ccrb_40m_2.toml")   # the case replays on its own
    assert sc.script.segments[0].accel == -2.0 and not math.isnan(row["ttc_min_s"])


def test_an_unknown_case_is_one_error_line(tmp_path, capsys):
    code = main(["battery", "--out", str(tmp_path / "b"), "--cases", "nosuch", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and "nosuch" in err[0]
    assert not (tmp_path / "b").exists()

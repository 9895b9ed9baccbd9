"""The shipped scenarios pass validation at the default tolerances; run and validate agree (real SUMO runs)."""
import json
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main

SCENARIOS = Path(__file__).parents[1] / "scenarios"


def run_strict(name: str, out: Path, *extra) -> int:
    return main(["run", str(SCENARIOS / f"{name}.toml"), "--out", str(out), "--no-progress", "--strict", *extra])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["workzone_t15", "motorway_closure", "real_links", "real_ramp"])
def test_scenario_passes_validation_and_validate_agrees_with_run(name, tmp_path, capsys):
    out = tmp_path / name
    assert run_strict(name, out) == 0
    printed = capsys.readouterr().out
    assert "FAILED" not in printed and "VIOLATED" not in printed
    table = pd.read_csv(out / "validation.csv")
    summary = json.loads((out / "summary.json").read_text())["validation"]
    assert summary["passed"] and summary["verdict"] in ("holds", "predicted") and summary["failed"] == []
    assert set(table["verdict"]) <= {"holds", "predicted"}
    # validate redoes the check on the folder: the same verdicts, the same exit status
    assert main(["validate", str(out), "--strict"]) == 0
    again = pd.read_csv(out / "validation.csv")
    assert list(again["verdict"]) == list(table["verdict"]) and list(again["reason"]) == list(table["reason"])
    assert json.loads((out / "summary.json").read_text())["validation"] == summary


@pytest.mark.slow
def test_the_issues_scenario_verdict_by_verdict(tmp_path):
    """20 vehicles, T = 1.5 s, 30 -> 15 m/s: -1.17 % and +1.61 % from 1/T at the ramp loops, which failed before."""
    out = tmp_path / "t15"
    assert run_strict("workzone_t15", out) == 0
    v = pd.read_csv(out / "validation.csv").set_index("detector")
    assert v.at["e1_ramp_down", "flow_err"] < -0.01 and v.at["e1_ramp_up", "flow_err"] > 0.01
    assert v.at["e1_ramp_up", "verdict"] == "holds" and abs(v.at["e1_ramp_up", "flow_target_err"]) < 0.01
    # the drop: between Gamma* (+1.12 %) and 1/T, the first follower at Gamma*'s headway, the last nearly at T
    assert v.at["e1_ramp_down", "verdict"] == "predicted"
    assert v.at["e1_ramp_down", "docs"] == "docs/verdicts.md#predicted-on-a-ramp"
    assert 0.01 < v.at["e1_ramp_down", "flow_target_err"] < 0.015
    assert (v.drop(index="e1_ramp_down")["verdict"] == "holds").all()


@pytest.mark.slow
def test_a_run_that_ends_before_the_platoon_passes_says_not_reached(tmp_path, capsys):
    # scenario 1 with --end 60: the last of 100 vehicles is still 800 m before the first loop
    out = tmp_path / "short"
    assert run_strict("workzone", out, "--end", "60") == 0
    printed = capsys.readouterr().out
    table = pd.read_csv(out / "validation.csv")
    assert (table["verdict"] == "not reached").all() and "FAILED" not in printed
    assert "platoon vehicles passed it before the run ended at 60 s" in printed
    summary = json.loads((out / "summary.json").read_text())["validation"]
    assert summary["verdict"] == "not reached" and not summary["passed"] and summary["failed"] == []


@pytest.mark.slow
def test_strict_exits_1_on_a_real_failure_and_run_validate_check_agree(tmp_path, capsys):
    """SUMO's Krauss drives the short work zone: nowhere on the target curve, so its detectors fail."""
    from conftest import SHORT

    out = tmp_path / "krauss"
    args = ["run", str(SHORT), "--out", str(out), "--no-progress", "--set", "controller.model=krauss"]
    assert main(args) == 0                      # the run itself went well
    summary = json.loads((out / "summary.json").read_text())["validation"]
    assert summary["verdict"] == "fails" and summary["failed"]
    assert main([*args, "--strict"]) == 1
    assert main(["validate", str(out)]) == 0 and main(["validate", str(out), "--strict"]) == 1
    capsys.readouterr()
    assert main(["check", str(SHORT), "--run", str(out), "--strict", "--set", "controller.model=krauss"]) == 1
    printed = capsys.readouterr().out
    assert "the paper's law did not drive this platoon" in printed and "fails" in printed

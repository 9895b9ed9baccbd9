"""sumo-platoon falsify: a tiny random search in real SUMO, its worst case replayed to the last digit, bad input."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from sumo_platoon.analysis.robustness import robustness
from sumo_platoon.cli import main
from sumo_platoon.io.summary import read_summary
from sumo_platoon.scenario.battery import road_files
from sumo_platoon.scenario.falsification import load_study
from sumo_platoon.scenario.writer import scenario_toml
from sumo_platoon.sumo.prepare.network import build_network

pytest.importorskip("optuna")


@pytest.fixture
def study(tmp_path):
    files = road_files(20.0)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    build_network(tmp_path / "road.nod.xml", tmp_path / "road_20_00.edg.xml", tmp_path / "road.net.xml")
    base = {"simulation": {"end": 5.0}, "network": {"net": "road.net.xml"}, "route": {"edges": ["road"]},
            "platoon": {"vehicles": 3, "time_headway": 1.0, "speed": 20.0, "leader_position": 300.0,
                        "perturbations": [{"vehicle": 3, "dx": 0.0}]},
            "detectors": {"enabled": False}, "actuator": {"max_accel": 2.6, "max_decel": 9.0},
            "script": {"segments": [{"at": 1.0, "accel": -1.0}]}}
    (tmp_path / "base.toml").write_text(scenario_toml(base))

    def write(space: str, falsify: str = 'samplers = ["random"]', name: str = "study.toml"):
        path = tmp_path / name
        path.write_text(f'[falsify]\nscenario = "base.toml"\nseed = 4\n{falsify}\n\n[set]\n"sensor.delay" = 0.2\n\n'
                        f"[space]\n{space}\n")
        return path

    return write


SPACE = '"script.segments[0].accel" = [-9.0, 0.0]\n"platoon.perturbations[0].dx" = { low = -3.0, high = 3.0 }'


def test_a_random_search_of_three_and_its_worst_case_replayed_to_the_last_digit(study, tmp_path, capsys):
    path = study(SPACE)
    out = tmp_path / "out"
    code = main(["falsify", str(path), "--budget", "3", "--out", str(out), "--workers", "2", "--no-progress"])
    state = json.loads((out / "falsify.json").read_text())
    trials = pd.read_csv(out / "trials.csv")
    searched = trials[trials["search"] == "random"]
    assert len(searched) == 3 and searched["objective.gap"].notna().all()
    assert ((searched["x.script.segments[0].accel"] >= -9.0) & (searched["x.script.segments[0].accel"] <= 0.0)).all()
    worst = state["worst"]
    assert worst["value"] == searched["objective.gap"].min()
    assert code == (1 if worst["failed"] else 0) and (worst["value"] < 0) == worst["failed"]
    assert (out / "falsify.png").is_file() and (out / "worst_time_space.png").is_file()
    capsys.readouterr()
    assert main(["run", str(out / "worst.toml"), "--out", str(tmp_path / "replay"), "--no-progress"]) == 0
    assert robustness(read_summary(tmp_path / "replay" / "summary.json"), "gap") == worst["value"]


def test_the_nominal_value_is_the_base_scenarios(study):
    s = load_study(study(SPACE))
    assert s.nominal() == {"script.segments[0].accel": -1.0, "platoon.perturbations[0].dx": 0.0}
    assert s.overrides({"platoon.perturbations[0].dx": 1.5}) == {"sensor.delay": 0.2,
                                                                  "platoon.perturbations[0].dx": 1.5}


@pytest.mark.parametrize("space, args, words", [
    ('"sensor.delay" = [0.3, 0.1]', [], "[space].sensor.delay: low 0.3 > high 0.1"),
    ('"sensor.dela" = [0.0, 0.1]', [], "[space].sensor.dela = 0.0"),
    ('"sensor.delay" = [0.0, 0.1]', ["--budget", "0"], "--budget 0: must be at least 1"),
    ('"script.segments[3].accel" = [-1.0, 0.0]', [], "has 1 entry, so no entry [3]"),
])
def test_bad_input_is_one_error_line_and_exit_2(study, tmp_path, capsys, space, args, words):
    path = study(space)
    argv = ["falsify", str(path), "--out", str(tmp_path / "f"), "--no-progress"] + (args or ["--budget", "2"])
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and "error: " in err[0] and words in err[0], err
    assert not (tmp_path / "f").exists()


def test_an_unknown_objective_or_sampler_is_one_error_line(study, tmp_path, capsys):
    for falsify, words in (('objectives = ["speed"]', "[falsify].objectives: 'speed' is none of gap, ttc"),
                           ('samplers = ["grid"]', "[falsify].samplers: must list one or more of")):
        path = study(SPACE, falsify)
        code = main(["falsify", str(path), "--budget", "2", "--out", str(tmp_path / "f"), "--no-progress"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and words in err[0], err


class _Evaluator:
    """Stands in for the runs of a shrinking: a point fails where x > 0.5 and y > 0.2 (z does not matter)."""

    def __init__(self):
        self.points = []

    def evaluate(self, phase, points, workers, client, bar, numbers=None):
        self.points += points
        return [{"failed": p["x"] > 0.5 and p["y"] > 0.2, "objective.gap": -1.0} for p in points]


def test_shrinking_walks_back_to_the_nominal_point_while_it_still_fails(tmp_path):
    from types import SimpleNamespace

    from sumo_platoon.experiments.falsify import shrink
    from sumo_platoon.scenario.falsification import Bound, FalsifyStudy, FalsifyTable

    space = (Bound("x", 0.0, 1.0, False, 0.0), Bound("y", 0.0, 1.0, False, 0.0), Bound("z", 0.0, 1.0, False, 0.0))
    study = FalsifyStudy(tmp_path / "s.toml", FalsifyTable(scenario="b.toml", shrink_rounds=6), tmp_path, {}, space)
    ev = _Evaluator()
    out = shrink(study, ev, {"x": 1.0, "y": 1.0, "z": 1.0}, 2, 2, None, SimpleNamespace(total=0))
    p = out["point"]
    # the line from (1, 1, 1) towards 0 fails down to s > 0.5 (x decides); then z goes back to 0, x and y stay
    assert 0.5 < p["x"] < 0.52 and p["y"] == p["x"] and p["z"] == 0.0
    assert out["size"] < out["size_worst"] and out["runs"] == len(ev.points)


def test_the_same_command_goes_on_where_it_stopped(study, tmp_path, capsys):
    path = study(SPACE)
    out = tmp_path / "out"
    argv = ["falsify", str(path), "--out", str(out), "--workers", "1", "--no-progress", "--budget"]
    main(argv + ["1"])
    first = pd.read_csv(out / "trials.csv")
    main(argv + ["2"])   # one trial more, from optuna's search.db
    again = pd.read_csv(out / "trials.csv")
    searched = again[again["search"] == "random"]
    assert list(searched["trial"]) == [0, 1]
    pd.testing.assert_frame_equal(searched.iloc[:1].reset_index(drop=True),
                                  first[first["search"] == "random"].reset_index(drop=True), check_dtype=False)
    point = [c for c in searched.columns if c.startswith("x.")]
    assert not (searched.iloc[1][point] == searched.iloc[0][point]).all()   # a point of its own, not trial 0 again

"""The fleet: platoons in one pass give bit for bit what each platoon computed on its own gives."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.io.interrupts import SignalNote
from sumo_platoon.io.trajectories import read_trajectories
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo import run as simulation
from sumo_platoon.sumo.run.hooks import RunHook, default_hooks
from sumo_platoon.sumo.step.drivers import ChainPass
from tests.conftest import dump_toml, scenario_dict

DATA = Path(__file__).parent / "data"
VOLATILE = {"wall_seconds", "loop_seconds", "step_seconds", "loop_cpu_seconds", "sumo_command"}


class RemoveOne(RunHook):
    """Takes a member out of the middle of a batched platoon: it is lost, the one behind follows the next."""

    def after_step(self, p, kernel, state):
        if abs(state.time - 20.0) < 1e-9:
            kernel.remove_vehicles(["b.2"])


def four_platoons(tmp_path: Path, output: dict) -> Path:
    """Two lanes, a speed sign on lane 0, two platoons there (a, b), a radar one and a last one on lane 1:
    the fleet computes a pass for (a, b), the radar platoon's own, and a pass of one (c)."""
    sc = scenario_dict()
    sc["network"]["edges"] = str(DATA / "twolane.edg.xml")
    sc["simulation"]["end"] = 45.0
    sc["traffic"] = {"additional": [str(DATA / "vss_up.add.xml")]}
    sc["output"] = output
    del sc["platoon"]
    text = dump_toml(sc)
    for pl in ({"id": "a", "vehicles": 6, "time_headway": 1.0, "leader_position": 3300.0, "lane": 0},
               {"id": "b", "vehicles": 4, "time_headway": 1.3, "leader_position": 1000.0, "lane": 0},
               {"id": "d", "vehicles": 3, "time_headway": 1.0, "leader_position": 2500.0, "lane": 1,
                "leader": "radar"},
               {"id": "c", "vehicles": 5, "time_headway": 1.0, "leader_position": 1400.0, "lane": 1}):
        text += "\n[[platoons]]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in pl.items()) + "\n"
    text += '\n[[platoons.perturbations]]\nvehicle = 2\ndx = 3.0\n'   # on c, the last platoon
    path = tmp_path / "four.toml"
    path.write_text(text)
    return path


def _run(path: Path, out: Path, merge: bool) -> dict:
    sc = load_scenario(path)
    run = simulation.Run(sc, out, progress=False, hooks=[*default_hooks(), RemoveOne()], merge=merge)
    run.start()
    kinds = [type(d).__name__ for d, _, _ in run.fleet.layout.passes]
    run.execute()
    with SignalNote() as note:
        summary = run.conclude(note)
    assert summary["status"] == "completed", summary["cause"]
    return summary | {"passes": kinds}


def test_platoons_in_one_pass_step_exactly_like_each_on_its_own(tmp_path):
    for output in ({}, {"vehicles": [1, 3], "log_every": 3}):
        path = four_platoons(tmp_path, output)
        a = _run(path, tmp_path / "batched", merge=True)
        b = _run(path, tmp_path / "alone", merge=False)
        assert a.pop("passes") == ["ChainPass", "LawDriver", "ChainPass"]
        assert b.pop("passes") == ["LawDriver"] * 4
        # what happened is covered: arrivals, a lost member, a rebuilt profile
        assert any(f["vehicle"] == "b.2" for f in a["faults"]) and a["limit_changes"]
        last_seen = read_trajectories(tmp_path / "batched").groupby("vehicle")["time"].max()
        assert last_seen["a.1"] < 20.0 and last_seen["a.3"] < 30.0   # the first platoon arrives at the end
        pd.testing.assert_frame_equal(read_trajectories(tmp_path / "batched"), read_trajectories(tmp_path / "alone"))
        for name in ("vehicles.csv", "validation.csv"):
            assert (tmp_path / "batched" / name).read_bytes() == (tmp_path / "alone" / name).read_bytes(), name
        assert {k: v for k, v in a.items() if k not in VOLATILE} == {k: v for k, v in b.items() if k not in VOLATILE}


def test_state_of_a_platoon_is_its_part_of_the_fleet(tmp_path):
    path = four_platoons(tmp_path, {"vehicles": []})
    run = simulation.Run(load_scenario(path), tmp_path / "run", progress=False, hooks=[])
    run.start()
    run.loop.insert(run.cmd, lambda *a: None)
    run.loop.step()
    assert isinstance(run.fleet.layout.passes[0][0], ChainPass)
    whole = run.fleet.last_state
    second = run.fleet.state_of(run.fleet.platoons[1])
    assert list(second.ids) == [f"b.{i}" for i in range(1, 5)]
    assert list(second.index) == [1, 2, 3, 4]
    np.testing.assert_array_equal(second.x, whole.x[6:10])
    assert np.isnan(second.feedback.spacing_error[0]) and np.isnan(second.headway[0])   # b's leader
    run.kernel.close()

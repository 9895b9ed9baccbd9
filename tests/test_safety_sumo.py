"""The run's safety measures against SUMO's own account of the same run (its fcd-output with the leader).

SUMO's fcd-output, with ``--fcd-output.max-leader-distance``, writes each vehicle's speed, its leader's
speed and the bumper gap to it (``leaderGap``: SUMO's getLeader distance plus the minGap) at every step.
The same measures computed from those columns must be the run's, vehicle by vehicle: the run's gaps come
from the route coordinate of the platoon, SUMO's from its lanes.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from sumo_platoon.analysis import safety as sf
from sumo_platoon.io.summary import read_summary
from sumo_platoon.scenario import load_scenario
from sumo_platoon.sumo.run import run_scenario

#: SUMO writes its outputs to 2 decimals (``--precision``, which the run owns): a gap and a speed are each
#: known to +-0.005.  A time gap gap/v is then known to about 0.005/v + 0.005 gap/v^2 (< 1e-3 s here), a TTC
#: gap/dv to ttc (0.005/gap + 0.01/dv), RSS's distance (about v^2) to a few cm.
ROUNDING = 0.005
TIME_GAP_TOLERANCE_S = 1e-3
RSS_TOLERANCE_M = 0.05


def fcd_samples(path):
    """Each vehicle-step of an fcd-output: time, vehicle, speed, leaderGap (NaN: none), leaderSpeed."""
    rows = []
    for _, el in ET.iterparse(path):
        if el.tag == "timestep":
            t = float(el.get("time"))
            for v in el.iter("vehicle"):
                gap = float(v.get("leaderGap"))
                rows.append((t, v.get("id"), float(v.get("speed")), np.nan if gap < 0 else gap,
                             float(v.get("leaderSpeed"))))
            el.clear()
    return pd.DataFrame(rows, columns=["time", "vehicle", "speed", "gap", "speed_ahead"])


@pytest.fixture(scope="module")
def perturbed_run(tmp_path_factory):
    from conftest import apply_changes, dump_toml, scenario_dict

    tmp = tmp_path_factory.mktemp("safety_sumo")
    data = apply_changes(scenario_dict(), {
        "platoon": None, "output": {"fcd": "platoon"}, "detectors": {"enabled": False},
        "sumo": {"options": ["--fcd-output.max-leader-distance", "150"]}})
    # two platoons on one lane: the back one's head follows the front one's tail, SUMO's leader; in the front
    # one vehicle 3 starts 6 m too close and 2 m/s too fast: its follower closes in, TTC and DRAC become finite
    text = dump_toml(data)
    for pl in ({"id": "front", "vehicles": 5, "time_headway": 1.0, "leader_position": 700.0, "vehicle_length": 5.0,
                "perturbations": [{"vehicle": 3, "dx": 6.0, "dv": 2.0}]},
               {"id": "back", "vehicles": 3, "time_headway": 1.0, "leader_position": 590.0, "vehicle_length": 5.0}):
        text += "\n[[platoons]]\n" + "\n".join(f"{k} = {dump_value(v)}" for k, v in pl.items()) + "\n"
    path = tmp / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp / "run"
    summary = run_scenario(load_scenario(path), out, progress=False)
    assert summary["status"] == "completed"
    return out


def dump_value(v) -> str:
    from conftest import dump_toml

    return dump_toml({"t": {"v": v}}).splitlines()[1].split(" = ", 1)[1]


def test_the_run_measures_what_sumo_reports(perturbed_run):
    vehicles = pd.read_csv(perturbed_run / "vehicles.csv")
    summary = read_summary(perturbed_run / "summary.json")
    fcd = fcd_samples(perturbed_run / "fcd.xml")
    # the run reads the state SUMO writes at time t at the start of its step t + dt: its steps are fcd's times
    # from 0 to the one before the last
    fcd = fcd[fcd["time"] < summary["time_reached"] - summary["step_length"] - 1e-9]
    ids = list(vehicles["vehicle"])
    rss = sf.RssParameters(**{k: summary["safety"]["rss"][k] for k in sf.RssParameters._fields})
    acc = sf.SafetyAccumulator(len(ids), rss, summary["safety"]["ttc_threshold_s"], summary["step_length"])
    row = {v: k for k, v in enumerate(ids)}
    for _, step in fcd.groupby("time", sort=True):
        acc.update(step["vehicle"].map(row).to_numpy(), step["gap"].to_numpy(), step["speed"].to_numpy(),
                   step["speed_ahead"].to_numpy())
    sumo = acc.vehicle_table()
    assert (vehicles["steps"].to_numpy() == acc.steps[:len(ids)]).all()
    ttc = vehicles["ttc_min_s"].to_numpy()
    assert np.isfinite(ttc).sum() >= 3   # vehicles that closed in: the comparison below is not empty
    head = vehicles.index[vehicles["vehicle"] == "back.1"][0]
    assert np.isfinite(vehicles.loc[head, "time_gap_min_s"])   # the back platoon's head saw SUMO's leader
    assert (np.isnan(ttc) == np.isnan(sumo["ttc_min_s"])).all()
    off = np.abs(ttc - sumo["ttc_min_s"])[np.isfinite(ttc)]
    assert (off <= ttc_tolerance(fcd, row, len(ids))[np.isfinite(ttc)]).all(), (ttc, sumo["ttc_min_s"])
    np.testing.assert_allclose(vehicles["time_gap_min_s"], sumo["time_gap_min_s"], atol=TIME_GAP_TOLERANCE_S)
    np.testing.assert_allclose(vehicles["rss_margin_min_m"], sumo["rss_margin_min_m"], atol=RSS_TOLERANCE_M)
    for share in ("share_time_gap_below_0_8", "share_rss_violation"):
        # a vehicle-step exactly at a threshold may fall either side of it by the last decimal
        assert np.abs(vehicles[share].to_numpy() - sumo[share]).max() <= 1.0 / vehicles["steps"].min()


def ttc_tolerance(fcd: pd.DataFrame, row: dict, n: int) -> np.ndarray:
    """Per vehicle, how far SUMO's rounding moves its smallest TTC: ttc (0.005/gap + 0.01/dv) at that sample."""
    dv = fcd["speed"] - fcd["speed_ahead"]
    closing = fcd[(dv > 0) & fcd["gap"].notna()].assign(dv=dv)
    closing = closing.assign(ttc=closing["gap"] / closing["dv"])
    at = closing.loc[closing.groupby("vehicle")["ttc"].idxmin()]
    tol = np.zeros(n)
    bound = at["ttc"] * (ROUNDING / at["gap"] + 2 * ROUNDING / at["dv"])
    tol[at["vehicle"].map(row).to_numpy()] = 1.5 * bound.to_numpy() + 1e-9
    return tol

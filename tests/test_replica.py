"""The real platoon controller driven by the replica kernel (no SUMO), and the replica against SUMO."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replica import ReplicaKernel, drive, replica_platoon
from sumo_platoon.control import SPACING, SpeedProfile, delta
from sumo_platoon.sumo.plugin import drive_platoon
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]
FLAT = SpeedProfile.constant(20.0)
#: the paper's ramp: 20 -> 10 m/s over 500 m from x = 2500 m, back up after a 2500 m zone
WORKZONE = SpeedProfile(np.array([2500.0, 3000.0, 5500.0, 6000.0]), np.array([20.0, 10.0, 10.0, 20.0]))


def test_first_step_shrinks_the_spacing_error_by_1_minus_dt_minus_dt2_over_T():
    # Vehicle 3 moved 10 m forward: it is 10 m too close to vehicle 2, e2_3 = -10 m, e1_3 = 0.
    # Spacing branch u = (e2 + y_ahead - y)/T with all speeds 20: v_new = 20 + e2*dt/T; Euler moves x by
    # v_new*dt while vehicle 2 keeps 20, so e2' = e2 - (v_new - 20)*dt - T*(v_new - 20) = e2*(1 - dt^2/T - dt).
    dt, T = 0.1, 1.0
    kernel, ctl = replica_platoon(FLAT, 6, T, dt, 500.0, [{"vehicle": 3, "dx": 10.0}])
    first, second = drive(kernel, ctl, 2)
    assert first.feedback.mode[2] == SPACING
    assert first.feedback.spacing_error[2] == pytest.approx(-10.0)
    ratio = second.feedback.spacing_error[2] / first.feedback.spacing_error[2]
    assert ratio == pytest.approx(1 - dt - dt ** 2 / T, abs=1e-12)     # 0.89, not exp(-0.1) = 0.905


def test_delta_decays_on_the_paper_perturbation():
    """Lemma 1 on the replica: delta falls below delta0*exp(-0.3 t) and under 1 cm within 20 s."""
    kernel, ctl = replica_platoon(FLAT, 10, 1.0, 0.1, 1000.0, [{"vehicle": 3, "dx": 10.0}])
    states = drive(kernel, ctl, 300)
    d = np.array([delta(st.feedback.speed_error[2], st.feedback.spacing_error[2]) for st in states])
    t = np.array([st.time for st in states])
    assert d[0] == pytest.approx(10.0)
    assert np.all(d <= d[0] * np.exp(-0.3 * t) + 1e-9)
    assert d[t >= 20.0].max() < 0.01


def test_paper_ramp_keeps_the_headway_band_of_sumo():
    """100 vehicles through the paper's ramp, as in SUMO: followers stay within 1.4 % of T."""
    kernel, ctl = replica_platoon(WORKZONE, 100, 1.0, 0.1, 2400.0)
    states = drive(kernel, ctl, 4500)
    h = np.concatenate([st.headway[1:] for st in states])
    assert 0.986 < h.min() < 0.99 and 1.01 < h.max() < 1.014


def test_arrivals_leave_inside_step_and_the_platoon_empties():
    kernel, ctl = replica_platoon(FLAT, 3, 1.0, 0.1, 100.0, route_end=150.0)
    states = drive(kernel, ctl, 200)
    assert [st.ids.size for st in states][:1] == [3] and states[-1].ids.tolist() == ["p.3"]
    assert ctl.step() is None and ctl.lost == []      # arrived at the end: not lost


def test_a_vanished_member_is_lost_and_the_one_behind_follows_the_next():
    kernel, ctl = replica_platoon(FLAT, 5, 1.0, 0.1, 200.0)
    seen = []
    ctl.on_lost = lambda ids, time: seen.append((tuple(ids), time))
    drive(kernel, ctl, 10)
    kernel.remove("p.3")
    st = ctl.step()
    assert seen == [(("p.3",), pytest.approx(1.0))]
    assert st.ids.tolist() == ["p.1", "p.2", "p.4", "p.5"]
    assert st.headway[2] == pytest.approx(2.0)          # p.4 now two headways behind p.2


def test_the_controller_layer_runs_without_sumo():
    code = ("import sys, replica, numpy as np;"
            "from sumo_platoon.control import SpeedProfile;"
            "k, c = replica.replica_platoon(SpeedProfile.constant(20.0), 4, 1.0, 0.1, 100.0);"
            "replica.drive(k, c, 5);"
            "bad = [m for m in ('libsumo', 'traci', 'sumolib') if m in sys.modules];"
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT / "tests", capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
def test_replica_reproduces_sumo(tmp_path):
    """SUMO and the replica drive the same controller from the same state: the same trajectories."""
    from conftest import SHORT

    from sumo_platoon.cli import main
    from sumo_platoon.scenario import load_scenario
    from sumo_platoon.sumo.prepare.inputs import prepare

    change = ["--set", "platoon.perturbations=[{vehicle = 3, dx = 5.0}]", "--set", "detectors.enabled=false"]
    assert main(["run", str(SHORT), "--out", str(tmp_path / "run"), "--no-progress", *change]) == 0
    sc = load_scenario(SHORT, {"platoon.perturbations": [{"vehicle": 3, "dx": 5.0}]})
    pp = prepare(sc, tmp_path / "prep").platoons[0]
    dt = sc.simulation.step_length
    kernel = ReplicaKernel(pp.ids, pp.depart_x, pp.y0, dt)
    kernel.dist[:] = pp.x0 - pp.depart_x
    ctl = drive_platoon(kernel, pp.ids, pp.profile, pp.config.time_headway, dt, pp.depart_x,
                        pp.config.vehicle_length)
    states = drive(kernel, ctl, int(round(sc.simulation.end / dt)) - 1)
    mine = pd.concat(pd.DataFrame({"time": round(st.time + dt, 6), "vehicle": st.ids, "x": st.x, "speed": st.speed})
                     for st in states)
    sumo = read_trajectories(tmp_path / "run", ["time", "vehicle", "x", "speed"])
    sumo["time"] = sumo["time"].round(6)
    both = mine.merge(sumo, on=["time", "vehicle"], suffixes=("", "_sumo"))
    assert len(both) == len(sumo)
    assert (both["x"] - both["x_sumo"]).abs().max() < 1e-6
    assert (both["speed"] - both["speed_sumo"]).abs().max() < 1e-6

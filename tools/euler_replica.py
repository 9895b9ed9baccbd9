"""A numpy stand-in for SUMO's position update, to explore many controller settings fast.

It drives the real :class:`~sumo_platoon.controller.PlatoonController` with a
kernel that integrates exactly as SUMO does under speed mode 32 (Euler:
``x += v_new*dt``; ballistic: ``x += (v_old + v_new)/2*dt``), on a straight
road, without any other vehicle.  Figures that go into the README come from
real SUMO runs (tools/discretization_study.py); this is for searching.

    python tools/euler_replica.py scenarios/workzone.toml --set controller.speed_gain=5
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sumo_platoon.actuation import ControlOptions  # noqa: E402
from sumo_platoon.scenario import parse_value  # noqa: E402
from sumo_platoon.controller import PlatoonController  # noqa: E402
from sumo_platoon.scenario import load_scenario  # noqa: E402
from sumo_platoon.simulation import prepare  # noqa: E402


class ReplicaKernel:
    """Just the calls PlatoonController makes, with SUMO's position update."""

    def __init__(self, ids, y0, dt, ballistic=False):
        self.index = {v: i for i, v in enumerate(ids)}
        self.dist = np.zeros(len(ids))
        self.speed = np.asarray(y0, dtype=float).copy()
        self.command = self.speed.copy()
        self.dt = dt
        self.ballistic = ballistic
        self.t = 0.0

    def take_control(self, ids):
        pass

    def time(self):
        return self.t

    def read_motion(self, ids):
        return self.dist.copy(), self.speed.copy()

    def set_speeds(self, ids, speeds):
        self.command = np.asarray(speeds, dtype=float)

    def step(self):
        old = self.speed
        self.speed = self.command.copy()
        self.dist += (0.5 * (old + self.speed) if self.ballistic else self.speed) * self.dt
        self.t += self.dt


def run(sc: dict, record_delta_of=()) -> dict:
    """Headway band, max |e1|, max |u| and delta(t) of chosen vehicles for a scenario."""
    with tempfile.TemporaryDirectory() as tmp:
        p = prepare(sc, Path(tmp))
    pl, sim = sc["platoon"], sc["simulation"]
    dt = sim["step_length"]
    opts = ControlOptions.from_scenario(sc)
    k = ReplicaKernel(p.ids, p.y0, dt, sim["integrator"] == "ballistic")
    ctl = PlatoonController(k, p.ids, p.profile, pl["time_headway"], dt, p.x0, pl["vehicle_length"], opts)
    h_lo, h_hi, e1_max, u_max, gap_min = np.inf, -np.inf, 0.0, 0.0, np.inf
    deltas = {v: [] for v in record_delta_of}
    times = []
    steps = int(round(sim["end"] / dt))
    for _ in range(steps):
        st = ctl.step()
        h = st.headway[1:]
        h_lo, h_hi = min(h_lo, h.min()), max(h_hi, h.max())
        e1_max = max(e1_max, np.abs(st.feedback.speed_error).max())
        u_max = max(u_max, np.abs(st.feedback.accel).max())
        gap_min = min(gap_min, np.nanmin(st.gap))
        times.append(st.time)
        for v in record_delta_of:
            fb = st.feedback
            deltas[v].append(max(abs(fb.speed_error[v - 1]), abs(np.nan_to_num(fb.spacing_error[v - 1]))))
        k.step()
    return {"headway_min": h_lo, "headway_max": h_hi, "max_speed_error": e1_max, "max_abs_accel": u_max,
            "min_gap": gap_min, "time": np.array(times), "delta": {v: np.array(d) for v, d in deltas.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    over = {}
    for item in args.set:
        key, _, value = item.partition("=")
        over[key] = parse_value(value)
    r = run(load_scenario(args.scenario, over))
    print(f"headway [{r['headway_min']:.5f}, {r['headway_max']:.5f}] s  max|e1| {r['max_speed_error']:.4f} m/s  "
          f"max|u| {r['max_abs_accel']:.3f} m/s^2  min gap {r['min_gap']:.3f} m")


if __name__ == "__main__":
    main()

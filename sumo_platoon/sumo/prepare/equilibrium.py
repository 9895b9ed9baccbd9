"""Each SUMO model's own steady-state gap, measured with a two-vehicle SUMO run.

``[controller] initial_state = "equilibrium"`` starts a platoon driven by one
of SUMO's car-following models (:mod:`sumo_platoon.sumo.prepare.models`) on that model's
own steady state instead of the paper's target curve: every vehicle at the
leader's initial speed v, each bumper gap equal to the gap the model holds
behind a vehicle driving at v.  The paper's law keeps its start.

The gap is measured, not derived: SUMO's implementations add step-length
terms and limits to the textbook formulas, and Plexe's CC has its own law.
:func:`measure_gap` runs, in a child process (:mod:`~sumo_platoon.sumo.process.child`), the
model on a straight one-lane road whose limit is v (the desired speed of
both vehicles is then v): two vehicles of the platoon's type and T, both at
v, the follower ``minGap + T*v`` behind the leader's rear (Krauss's
analytic steady state, a first guess), for :data:`SETTLE_TIME` seconds, with
the same step length and integrator as the scenario.  The follower's gap at
the end is the steady-state gap; ``drift`` (its change over the last
:data:`DRIFT_WINDOW` seconds) says whether it has settled.  IDM has no
steady state at its desired speed (its equilibrium gap grows without bound
as v -> v0), so for it the gap is where the follower is after the settle
time, still drifting (``drift_m`` in ``equilibrium.json``): such a model
starts on its desired gap ``minGap + T*v`` instead, marked ``settled: false``.
SUMO's EIDM settles (at 10, 19.7 and 22.2 m/s its gap moved by less than
2e-9 m over the window).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ...control.target import perturb
from ...io.files import write_json
from ...io.trajectories import read_trajectories
from ...scenario import PlatoonTable
from ..process.child import run_child
from ..route.network import NetworkError
from .models import SUMO_MODELS
from .network import build_network

#: Seconds the two-vehicle measurement runs; the gap at its end is used [s].
SETTLE_TIME = 300.0
#: The drift reported is the gap's change over this last stretch [s].
DRIFT_WINDOW = 30.0
#: Settled: the gap changed by at most this share of itself over the last DRIFT_WINDOW.
SETTLED_DRIFT = 1e-3
#: The last vehicle's rear at least this far from the route's start [m] when the platoon is moved forward.
START_MARGIN = 1.0
#: Where the leader starts on the measurement road [m].
_LEADER_START = 100.0
#: Decimals of the measurement road's lane speed [m/s], in its edges file and netconvert's ``--precision``
#: (whose default, 2, would round the limit: 22.2222 -> 22.22 m/s, under the vehicles' depart speed).
_SPEED_DECIMALS = 9


def _scenario(model: str, pl: PlatoonTable, speed: float, step_length: float, integrator: str, tmp: Path,
              action_step_length: float | None = None) -> dict:
    """The two-vehicle measurement scenario on a straight road whose limit is ``speed``, files in ``tmp``."""
    length = float(pl.vehicle_length)
    T = float(pl.time_headway)
    guess = float(SUMO_MODELS[model].vtype(pl).get("minGap", 0.0)) + T * speed
    road = _LEADER_START + (SETTLE_TIME + 20.0) * max(speed, 1.0) + 200.0
    (tmp / "eq.nod.xml").write_text(
        f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{road:.3f}" y="0"/></nodes>\n', encoding="utf-8")
    (tmp / "eq.edg.xml").write_text(
        f'<edges><edge id="road" from="a" to="b" numLanes="1" speed="{max(speed, 0.1):.{_SPEED_DECIMALS}f}"/>'
        '</edges>\n', encoding="utf-8")
    net = build_network(tmp / "eq.nod.xml", tmp / "eq.edg.xml", tmp / "eq.net.xml",
                        ["--precision", str(_SPEED_DECIMALS)])
    return {
        "simulation": {"step_length": step_length, "end": SETTLE_TIME, "integrator": integrator},
        "network": {"net": str(net)},
        "route": {"edges": ["road"]},
        "platoon": {"id": "eq", "vehicles": 2, "time_headway": T, "speed": speed,
                    "leader_position": _LEADER_START + length + guess, "vehicle_length": length,
                    "perturbations": [{"vehicle": 2, "dx": -(guess + length - T * speed)}]},
        "controller": {"model": model} | ({} if action_step_length is None
                                          else {"action_step_length": action_step_length}),
        "detectors": {"enabled": False},
        "output": {"parquet": False},
    }


def measure_gap(model: str, pl: PlatoonTable, speed: float, step_length: float, integrator: str = "euler",
                action_step_length: float | None = None) -> dict:
    """The bumper gap [m] ``model`` holds behind a leader at ``speed`` [m/s] (see the module doc).

    Returns a dict with ``gap_m``, ``follower_speed_mps``, ``drift_m`` and
    the measurement's settings; raises RuntimeError if the run failed.
    """
    with tempfile.TemporaryDirectory(prefix="sumo_platoon_eq_") as tmp:
        tmp = Path(tmp)
        try:
            data = _scenario(model, pl, float(speed), float(step_length), integrator, tmp, action_step_length)
        except NetworkError as exc:
            raise RuntimeError(f"the equilibrium measurement of model '{model}' has no road: {exc}") from None
        spec = {"scenario_data": data,
                "source": f"<equilibrium {model}>", "out_dir": str(tmp / "run"), "hooks": []}
        result = run_child(spec, tmp / "spec" / "spec.json")
        if result["status"] not in ("completed",):
            what = f"ended with status {result['status']}: {result.get('error') or result.get('reason')}"
            raise RuntimeError(f"the equilibrium measurement of model '{model}' {what}")
        traj = read_trajectories(tmp / "run", ["time", "index", "gap", "speed"])
    f = traj[traj["index"] == 2].sort_values("time")
    last = f.iloc[-1]
    before = f[f["time"] <= last["time"] - DRIFT_WINDOW + 1e-9].iloc[-1]
    return {"model": model, "speed_mps": float(speed), "gap_m": float(last["gap"]),
            "follower_speed_mps": float(last["speed"]), "drift_m": float(last["gap"] - before["gap"]),
            "initial_gap_m": float(f.iloc[0]["gap"]), "settle_time_s": SETTLE_TIME, "status": result["status"]}


def equilibrium_start(profile, pl: PlatoonTable, model: str, step_length: float, integrator: str,
                      action_step_length: float | None = None):
    """Initial positions and speeds on ``model``'s own steady state, and the measurement.

    Every vehicle at the leader's initial speed of the shared start
    (v_d at the leader, or ``[platoon] speed``), front-to-front spacing
    ``length + gap``; perturbations are added as for the shared start.  A
    model whose gap has not settled (IDM at its desired speed) starts on its
    desired gap ``minGap + T*v`` (``settled`` false).  The leader keeps its
    position when the longer platoon fits behind it on the route; otherwise
    the platoon moves forward until the last vehicle's rear is
    :data:`START_MARGIN` from the route's start (``leader_moved_m``).
    """
    speed = float(profile(pl.leader_position) if pl.speed is None else pl.speed)
    m = measure_gap(model, pl, speed, step_length, integrator, action_step_length)
    m["settled"] = abs(m["drift_m"]) <= SETTLED_DRIFT * max(m["gap_m"], 1.0)
    if not m["settled"]:
        m["gap_m"] = m["initial_gap_m"]   # no steady state at this speed: the model's desired gap
    n = int(pl.vehicles)
    length = float(pl.vehicle_length)
    spacing = length + m["gap_m"]
    leader = max(float(pl.leader_position), (n - 1) * spacing + length + START_MARGIN)
    m["leader_position_m"] = leader
    m["leader_moved_m"] = leader - float(pl.leader_position)
    x, y = perturb(leader - spacing * np.arange(n), np.full(n, speed), pl.perturbations)
    return x, y, m


def write_record(out_dir: Path, records: dict) -> None:
    """``equilibrium.json``: per platoon, the measured steady state it started on."""
    write_json(Path(out_dir) / "equilibrium.json", records)


__all__ = ["measure_gap", "equilibrium_start", "write_record", "SETTLE_TIME", "DRIFT_WINDOW"]

"""The co-simulation: a scenario run in SUMO with the platoon under the paper's law.

One step of the loop, in order:

1. the :class:`~sumo_platoon.controller.PlatoonController` reads every
   member's odometer and speed, computes x, v_d(x), v_d'(x) and the switched
   feedback on whole arrays, and applies ``setSpeed(v + u*dt)``;
2. the state and command are logged;
3. SUMO steps; collisions are counted and arrived vehicles leave the platoon.
"""
from __future__ import annotations

import sys
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from . import __version__, theorem
from .actuation import ControlOptions
from .control import MODE_NAMES
from .controller import PlatoonController
from .kernel import SumoError, SumoKernel
from .metrics import RunningStats
from .network import Network, NetworkError, RouteGeometry, build_network, route_geometry, sumo_binary
from .outputs import TrajectoryWriter, write_csv, write_json
from .platoon import PlacementError, check_fits, initial_state
from .profile import ProfileError, SpeedProfile
from .scenario import ScenarioError


@dataclass
class Prepared:
    """Everything a run needs, computed before SUMO starts."""

    scenario: dict
    out_dir: Path
    net_path: Path
    geometry: RouteGeometry
    profile: SpeedProfile
    x0: np.ndarray
    y0: np.ndarray
    ids: list[str]
    routes_path: Path
    depart_x: np.ndarray   # route position of each vehicle's depart point [m]
    extra_files: dict = field(default_factory=dict)


def speed_profile(geometry: RouteGeometry, ramp_length: float) -> SpeedProfile:
    """v_d(x) from the speed limits of the platoon's lane on each route edge."""
    return SpeedProfile.from_limits(geometry.start, geometry.end, geometry.speed_limit, ramp_length)


def prepare(sc: dict, out_dir: Path) -> Prepared:
    """Build the network, the profile and the platoon; write the route file.

    Problems a user can fix are raised as :class:`ScenarioError`.
    """
    src = sc.get("_source", "<scenario>")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    net_cfg = sc["network"]
    try:
        if net_cfg.get("net"):
            net_path = Path(net_cfg["net"])
        else:
            net_path = build_network(Path(net_cfg["nodes"]), Path(net_cfg["edges"]), out_dir / "network.net.xml")
        net = Network.read(net_path)
        pl = sc["platoon"]
        geometry = route_geometry(net, sc["route"]["edges"], pl["lane"])
    except NetworkError as exc:
        raise ScenarioError([f"{src}: [network]/[route]: {exc}"]) from None
    try:
        profile = speed_profile(geometry, sc["profile"]["ramp_length"])
        profile.check_theorem(pl["time_headway"])
    except ProfileError as exc:
        raise ScenarioError([f"{src}: [profile].ramp_length: {exc}"]) from None
    offset = ControlOptions.from_scenario(sc).spacing_offset(pl["vehicle_length"])
    x0, y0 = initial_state(profile, pl["vehicles"], pl["time_headway"], pl["leader_position"],
                           pl["speed"], pl["perturbations"], offset)
    try:
        check_fits(x0, y0, pl["vehicle_length"], geometry)
    except PlacementError as exc:
        raise ScenarioError([f"{src}: [platoon]: {exc}"]) from None
    ids = [f"{pl['id']}.{i + 1}" for i in range(pl["vehicles"])]
    routes_path, depart_x = write_routes(out_dir / "platoon.rou.xml", sc, geometry, ids, x0, y0)
    return Prepared(sc, out_dir, net_path, geometry, profile, x0, y0, ids, routes_path, depart_x)


def vtype_attributes(sc: dict) -> dict:
    """vType attributes for platoon vehicles under the paper's law.

    SUMO's car-following model is overridden by setSpeed every step; its
    limits are set wide so that nothing of SUMO's clamps the command.
    """
    return {"length": sc["platoon"]["vehicle_length"], "minGap": 0.0, "accel": 50.0, "decel": 50.0,
            "emergencyDecel": 50.0, "maxSpeed": 100.0, "speedFactor": 1.0, "speedDev": 0.0, "sigma": 0.0}


def write_routes(path: Path, sc: dict, geometry: RouteGeometry, ids, x0, y0) -> tuple[Path, np.ndarray]:
    """SUMO route file inserting the platoon exactly at (x0, y0) at time 0.

    Each vehicle's route starts on the edge its front is on, with
    ``insertionChecks="none"`` so SUMO does not shift or delay anyone.
    """
    k, pos = geometry.locate(x0)
    attrs = " ".join(f'{a}="{v}"' for a, v in vtype_attributes(sc).items())
    lines = ["<routes>", f'    <vType id="platoon_type" {attrs}/>']
    for vid, ki, p, y in zip(ids, k, pos, y0):
        edges = " ".join(geometry.edges[ki:])
        lines.append(
            f'    <vehicle id={quoteattr(vid)} type="platoon_type" depart="0" departPos="{p:.9f}" '
            f'departSpeed="{y:.9f}" departLane="{geometry.lane_index[ki]}" insertionChecks="none">'
            f'<route edges="{edges}"/></vehicle>')
    lines.append("</routes>")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    depart_x = geometry.start[k] + pos
    return path, depart_x


def sumo_command(p: Prepared) -> list[str]:
    sim = p.scenario["simulation"]
    cmd = [sumo_binary("sumo"), "--net-file", str(p.net_path), "--route-files", str(p.routes_path),
           "--begin", "0", "--end", repr(float(sim["end"])), "--step-length", repr(float(sim["step_length"])),
           "--seed", str(sim["seed"]),
           "--collision.action", "warn", "--collision.mingap-factor", "0", "--collision.check-junctions", "true",
           "--collision-output", str(p.out_dir / "collisions.xml"),
           "--tripinfo-output", str(p.out_dir / "tripinfo.xml"),
           "--time-to-teleport", "-1", "--no-step-log", "true", "--log", str(p.out_dir / "sumo.log")]
    if sim["integrator"] == "ballistic":
        cmd += ["--step-method.ballistic", "true"]
    return cmd


class Progress:
    """A one-line progress bar on stderr (only on a terminal unless forced)."""

    def __init__(self, total: float, enabled: bool = True, label: str = "sumo-platoon"):
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.label = label
        self._last = -1

    def update(self, t: float, extra: str = "") -> None:
        if not self.enabled:
            return
        pct = int(100 * min(t / self.total, 1.0)) if self.total > 0 else 100
        if pct != self._last:
            self._last = pct
            bar = "#" * (pct // 4) + "." * (25 - pct // 4)
            sys.stderr.write(f"\r{self.label} [{bar}] {pct:3d}%  t={t:7.1f} s {extra}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


class RunHook:
    """Extension point of a run (detectors, emissions, validation...).

    Subclass and override what you need; register with :func:`register_hook`.
    Hooks run in registration order.
    """

    def sumo_args(self, p: Prepared) -> list[str]:
        """Extra SUMO command-line arguments (e.g. additional files)."""
        return []

    def on_start(self, p: Prepared, kernel: SumoKernel) -> None:
        """Called once the platoon is inserted, before the first control step."""

    def after_step(self, p: Prepared, kernel: SumoKernel, state) -> None:
        """Called after each SUMO step with the state that was applied."""

    def after_run(self, p: Prepared, summary: dict) -> None:
        """Called after SUMO closed; may add entries to ``summary``."""


RUN_HOOKS: list[type[RunHook]] = []


def register_hook(cls: type[RunHook]) -> type[RunHook]:
    """Class decorator: run this hook in every scenario run."""
    RUN_HOOKS.append(cls)
    return cls


def log_columns(state) -> dict:
    """One step of a platoon as ``trajectories.csv`` columns (edge/lane filled by the caller)."""
    fb = state.feedback
    return {"time": np.full(state.ids.size, state.time), "vehicle": state.ids, "index": state.index,
            "x": state.x, "speed": state.speed, "accel": fb.accel, "mode": MODE_NAMES[fb.mode],
            "e1": fb.speed_error, "e2": fb.spacing_error, "v_desired": state.v_desired,
            "headway": state.headway, "gap": state.gap}


def run_scenario(sc: dict, out_dir: Path, progress: bool = True, backend: str = "libsumo") -> dict:
    """Run a validated scenario; write the run folder; return the summary dict."""
    t_wall = wallclock.perf_counter()
    p = prepare(sc, out_dir)
    sim, pl = sc["simulation"], sc["platoon"]
    dt = float(sim["step_length"])
    end = float(sim["end"])
    log_every = int(sc["output"]["log_every"])
    write_json(p.out_dir / "scenario.json", {k: v for k, v in sc.items()})
    write_csv(p.out_dir / "profile.csv", _profile_frame(p.profile))

    hooks = [h() for h in RUN_HOOKS]
    kernel = SumoKernel(backend)
    cmd = sumo_command(p) + [a for h in hooks for a in h.sumo_args(p)]
    controller = PlatoonController(kernel, p.ids, p.profile, pl["time_headway"], dt, p.depart_x,
                                   pl["vehicle_length"], ControlOptions.from_scenario(sc))
    guarantees = theorem.assess(p, controller.options)
    for line in guarantees.warnings:
        print(f"warning: {line}", file=sys.stderr)
    status, cause = "completed", ""
    stats = RunningStats(len(p.ids))
    collisions: list = []
    steps = 0
    writer = TrajectoryWriter(p.out_dir, parquet=sc["output"]["parquet"])
    bar = Progress(end, progress)
    kernel.start(cmd)
    try:
        kernel.step()  # inserts the platoon at t = dt without moving it
        present = set(kernel.vehicle_ids())
        missing = [i for i in p.ids if i not in present]
        if missing:
            raise SumoError(f"SUMO did not insert {len(missing)} platoon vehicle(s), first {missing[0]}; see sumo.log")
        controller.attach()
        for h in hooks:
            h.on_start(p, kernel)
        while kernel.time() < end - 0.5 * dt:
            state = controller.step()          # read, compute, apply
            if state is None:
                break
            stats.update(state.index - 1, state.headway, state.feedback.speed_error, state.feedback.accel,
                         state.gap)
            if steps % log_every == 0:
                edges, lanes = kernel.read_location(state.ids)
                writer.append(log_columns(state) | {"edge": np.array(edges, dtype=object), "lane": lanes})
            kernel.step()
            steps += 1
            for h in hooks:
                h.after_step(p, kernel, state)
            new = kernel.collisions()
            if new:
                collisions += new
                if sim["on_collision"] == "stop":
                    status, cause = "collision", _describe_collision(new[0])
                    break
            controller.drop(kernel.arrived_ids())
            bar.update(state.time)
    except KeyboardInterrupt:
        status, cause = "interrupted", "interrupted by the user (Ctrl-C)"
    except kernel.errors as exc:
        status, cause = "sumo_error", f"SUMO error at t = {kernel.time():.2f} s: {exc}"
    except SumoError as exc:
        status, cause = "sumo_error", str(exc)
    finally:
        bar.close()
        writer.close()
        sumo_version = kernel.version()
        kernel.close()

    per_vehicle = stats.frame(p.ids)
    write_csv(p.out_dir / "vehicles.csv", per_vehicle)
    summary = stats.summary(per_vehicle)
    summary.update({
        "status": status, "cause": cause, "vehicles": len(p.ids), "steps": steps,
        "time_end": steps * dt, "step_length": dt, "time_headway": float(pl["time_headway"]),
        "collisions": len({(c.collider, c.victim) for c in collisions}),
        "collision_events": [c.__dict__ for c in collisions[:100]],
        "profile_lipschitz": p.profile.lipschitz, "profile_v_min": p.profile.v_min,
        "sumo_version": sumo_version, "package_version": __version__,
        "sumo_command": cmd, "trajectory_rows": writer.rows_written,
    })
    summary["theorem"] = guarantees.as_dict() | {"observed": theorem.observed(p.out_dir, summary, guarantees)}
    for h in hooks:
        h.after_run(p, summary)
    summary["wall_seconds"] = wallclock.perf_counter() - t_wall
    write_json(p.out_dir / "summary.json", summary)
    return summary


def _describe_collision(c) -> str:
    return f"collision at t = {c.time:.2f} s: {c.collider} hit {c.victim} on lane {c.lane} at {c.pos:.2f} m"


def _profile_frame(profile: SpeedProfile):
    import pandas as pd

    return pd.DataFrame({"x": profile.knots_x, "v_desired": profile.knots_v})

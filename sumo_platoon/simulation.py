"""The co-simulation: a scenario run in SUMO with the platoon under the paper's law.

One step of the loop, in order:

1. the :class:`~sumo_platoon.controller.PlatoonController` reads every
   member's odometer and speed, computes x, v_d(x), v_d'(x) and the switched
   feedback on whole arrays, and applies ``setSpeed(v + u*dt)``;
2. the state and command are logged;
3. SUMO steps; collisions are counted and arrived vehicles leave the platoon.
"""
from __future__ import annotations

import shlex
import sys
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from . import __version__, models, theorem
from .actuation import ControlOptions
from .closure import check_can_stop, plan_moves
from .control import MODE_NAMES
from .controller import SumoDrivenController
from .kernel import SumoError, SumoKernel
from .metrics import RunningStats
from .network import Network, NetworkError, RouteGeometry, build_network, route_geometry, sumo_binary
from .outputs import TrajectoryWriter, write_csv, write_json, write_text
from .platoon import PlacementError, check_fits, initial_state
from .plugin import Platoon
from .profile import ProfileError, SpeedProfile
from .scenario import ScenarioError
from .traffic import additional_files, check_additional, route_files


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
    platoons: list = field(default_factory=list)   # every PreparedPlatoon; the fields above are the first's


def speed_profile(geometry: RouteGeometry, ramp_length: float) -> SpeedProfile:
    """v_d(x) from the speed limits of the platoon's lane on each route edge."""
    return SpeedProfile.from_limits(geometry.start, geometry.end, geometry.speed_limit, ramp_length)


@dataclass
class PreparedPlatoon:
    """One platoon of a scenario, ready to insert."""

    config: dict           # its [platoon] / [[platoons]] table
    geometry: RouteGeometry
    profile: SpeedProfile
    x0: np.ndarray
    y0: np.ndarray
    ids: list[str]
    depart_x: np.ndarray | None = None
    equilibrium: dict | None = None   # the measured steady state of initial_state = "equilibrium"


def prepare_platoon(sc: dict, net: Network, pl: dict, where: str) -> PreparedPlatoon:
    """Geometry, profile and initial state of one platoon (ScenarioError on a user mistake)."""
    src = sc.get("_source", "<scenario>")
    try:
        geometry = route_geometry(net, sc["route"]["edges"], pl["lane"], pl["change_lanes"])
    except NetworkError as exc:
        raise ScenarioError([f"{src}: [network]/[route]{where}: {exc}"]) from None
    try:
        profile = speed_profile(geometry, sc["profile"]["ramp_length"])
        profile.check_theorem(pl["time_headway"])
    except ProfileError as exc:
        raise ScenarioError([f"{src}: [profile].ramp_length{where}: {exc}"]) from None
    offset = ControlOptions.from_scenario(sc, pl).spacing_offset(pl["vehicle_length"])
    x0, y0 = initial_state(profile, pl["vehicles"], pl["time_headway"], pl["leader_position"],
                           pl["speed"], pl["perturbations"], offset)
    equilibrium = None
    if sc["controller"]["initial_state"] == "equilibrium" and sc["controller"]["model"] != "paper":
        from .equilibrium import equilibrium_start

        try:
            x0, y0, equilibrium = equilibrium_start(profile, pl, sc["controller"]["model"],
                                                    sc["simulation"]["step_length"], sc["simulation"]["integrator"])
        except RuntimeError as exc:
            raise ScenarioError([f"{src}: [controller].initial_state{where}: {exc}"]) from None
    try:
        check_fits(x0, y0, pl["vehicle_length"], geometry)
    except PlacementError as exc:
        raise ScenarioError([f"{src}: [platoon]{where}: {exc}"]) from None
    stop = check_can_stop(plan_moves(geometry, pl["move_before"], pl["move_decel"]), x0, y0,
                          sc["simulation"]["step_length"])
    if stop:
        raise ScenarioError([f"{src}: [platoon]{where}.leader_position: {p}" for p in stop])
    ids = [f"{pl['id']}.{i + 1}" for i in range(pl["vehicles"])]
    return PreparedPlatoon(pl, geometry, profile, x0, y0, ids, equilibrium=equilibrium)


def check_apart(platoons: list[PreparedPlatoon]) -> list[str]:
    """Platoons that start on the same lane must not overlap."""
    problems = []
    for i, a in enumerate(platoons):
        for b in platoons[i + 1:]:
            if a.geometry.lane_ids[0] != b.geometry.lane_ids[0]:
                continue
            a_lo, a_hi = a.x0.min() - a.config["vehicle_length"], a.x0.max()
            b_lo, b_hi = b.x0.min() - b.config["vehicle_length"], b.x0.max()
            if a_lo < b_hi and b_lo < a_hi:
                problems.append(f"[[platoons]]: platoons '{a.config['id']}' ({a_lo:.1f}..{a_hi:.1f} m) and "
                                f"'{b.config['id']}' ({b_lo:.1f}..{b_hi:.1f} m) overlap on lane "
                                f"{a.geometry.lane_index[0]}: move one leader_position")
    return problems


def prepare(sc: dict, out_dir: Path) -> Prepared:
    """Build the network, the profiles and the platoons; write the route file.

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
    except NetworkError as exc:
        raise ScenarioError([f"{src}: [network]/[route]: {exc}"]) from None
    configs = sc.get("platoons") or [sc["platoon"]]
    several = len(configs) > 1
    platoons = [prepare_platoon(sc, net, pl, f" (platoon '{pl['id']}')" if several else "") for pl in configs]
    problems = check_additional(sc, net, platoons[0].geometry.edges) + check_apart(platoons)
    if problems:
        raise ScenarioError([f"{src}: {p}" for p in problems])
    routes_path = write_routes(out_dir / "platoon.rou.xml", platoons, sc["controller"]["model"])
    if any(pp.equilibrium for pp in platoons):
        from .equilibrium import write_record

        write_record(out_dir, {pp.config["id"]: pp.equilibrium for pp in platoons if pp.equilibrium})
    first = platoons[0]
    return Prepared(sc, out_dir, net_path, first.geometry, first.profile, first.x0, first.y0, first.ids,
                    routes_path, first.depart_x, platoons=platoons)


def vtype_attributes(pl: dict) -> dict:
    """vType attributes for platoon vehicles under the paper's law.

    SUMO's car-following model is overridden by setSpeed every step; its
    limits are set wide so that nothing of SUMO's clamps the command.
    """
    return {"length": pl["vehicle_length"], "minGap": 0.0, "accel": 50.0, "decel": 50.0,
            "emergencyDecel": 50.0, "maxSpeed": 100.0, "speedFactor": 1.0, "speedDev": 0.0, "sigma": 0.0}


def write_routes(path: Path, platoons: list[PreparedPlatoon], model: str = "paper") -> Path:
    """SUMO route file inserting every platoon exactly at (x0, y0) at time 0.

    Each vehicle's route starts on the edge its front is on, with
    ``insertionChecks="none"`` so SUMO does not shift or delay anyone.
    Sets each platoon's ``depart_x`` (route position of the depart point).
    """
    lines = ["<routes>"]
    for pp in platoons:
        vtype = "platoon_type" if len(platoons) == 1 else f"{pp.config['id']}_type"
        attrs = " ".join(f'{a}="{v}"' for a, v in models.vtype_attributes(model, pp.config).items())
        lines.append(f'    <vType id={quoteattr(vtype)} {attrs}/>')
    for pp in platoons:
        vtype = "platoon_type" if len(platoons) == 1 else f"{pp.config['id']}_type"
        geometry = pp.geometry
        k, pos = geometry.locate(pp.x0)
        for vid, ki, p, y in zip(pp.ids, k, pos, pp.y0):
            edges = " ".join(geometry.edges[ki:])
            lines.append(
                f'    <vehicle id={quoteattr(vid)} type={quoteattr(vtype)} depart="0" departPos="{p:.9f}" '
                f'departSpeed="{y:.9f}" departLane="{geometry.lane_index[ki]}" insertionChecks="none">'
                f'<route edges="{edges}"/></vehicle>')
        pp.depart_x = geometry.start[k] + pos
    lines.append("</routes>")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def sumo_command(p: Prepared) -> list[str]:
    sim = p.scenario["simulation"]
    routes = ",".join([str(p.routes_path)] + route_files(p.scenario))
    cmd = [sumo_binary("sumo"), "--net-file", str(p.net_path), "--route-files", routes,
           "--begin", "0", "--end", repr(float(sim["end"])), "--step-length", repr(float(sim["step_length"])),
           "--seed", str(sim["seed"]),
           "--collision.action", "warn", "--collision.mingap-factor", "0", "--collision.check-junctions", "true",
           "--collision-output", str(p.out_dir / "collisions.xml"),
           "--tripinfo-output", str(p.out_dir / "tripinfo.xml"),
           "--time-to-teleport", "-1", "--no-step-log", "true", "--log", str(p.out_dir / "sumo.log")]
    if sim["integrator"] == "ballistic":
        cmd += ["--step-method.ballistic", "true"]
    if additional_files(p.scenario):
        cmd += ["--additional-files", ",".join(additional_files(p.scenario))]
    return cmd


#: SUMO options that take a comma-separated list and may be given only once.
LIST_OPTIONS = ("--additional-files", "--route-files")


def merge_list_options(cmd: list[str]) -> list[str]:
    """Join repeated list options (several hooks adding additional files) into one, in order.

    SUMO refuses an option given twice.
    """
    out, merged = [], {}
    i = 0
    while i < len(cmd):
        if cmd[i] in LIST_OPTIONS and i + 1 < len(cmd):
            if cmd[i] in merged:
                out[merged[cmd[i]]] += "," + cmd[i + 1]
            else:
                out += [cmd[i], cmd[i + 1]]
                merged[cmd[i]] = len(out) - 1
            i += 2
        else:
            out.append(cmd[i])
            i += 1
    return out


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


def make_controller(kernel: SumoKernel, sc: dict, pp: PreparedPlatoon, dt: float) -> Platoon:
    """The controller of one prepared platoon; read-only when one of SUMO's own models drives it."""
    pl = pp.config
    model = sc["controller"]["model"]
    if model != "paper":
        spec = models.SUMO_MODELS[model]
        return SumoDrivenController(kernel, pp.ids, pp.profile, pl["time_headway"], dt, pp.depart_x,
                                    pl["vehicle_length"], parameters=spec.vehicle_parameters(pl),
                                    cruise_parameter=spec.cruise_parameter)
    ctl = Platoon(kernel, pp.ids, pp.profile, pl["time_headway"], dt, pp.depart_x, pl["vehicle_length"],
                  geometry=pp.geometry, ramp_length=sc["profile"]["ramp_length"], leader=pl["leader"],
                  sensor_range=pl["sensor_range"], safety_decel=pl["safety_decel"],
                  lane_moves=plan_moves(pp.geometry, pl["move_before"], pl["move_decel"]),
                  limit_change_time=sc["profile"]["limit_change_time"])
    ctl.configure(ControlOptions.from_scenario(sc, pl))
    return ctl


def log_columns(state, rows=None) -> dict:
    """One step of a platoon as ``trajectories.csv`` columns (edge/lane filled by the caller).

    ``rows`` (positions in the state's arrays) selects the vehicles to log.
    ``mode`` stays an integer code: the writer turns it into its label once
    per chunk rather than once per step.
    """
    fb = state.feedback
    cols = {"vehicle": state.ids, "index": state.index, "x": state.x, "speed": state.speed, "accel": fb.accel,
            "mode": fb.mode, "e1": fb.speed_error, "e2": fb.spacing_error, "v_desired": state.v_desired,
            "headway": state.headway, "gap": state.gap}
    if rows is not None:
        cols = {k: v[rows] for k, v in cols.items()}
    return {"time": np.full(cols["index"].size, state.time)} | cols


def _log_selection(sc: dict, n: int):
    """Boolean mask over a platoon of n of the vehicles to log (None: all)."""
    chosen = sc["output"].get("vehicles")
    if chosen is None:
        return None
    mask = np.zeros(n, dtype=bool)
    chosen = np.asarray(chosen, dtype=int)
    mask[chosen[chosen <= n] - 1] = True
    return mask


def _log_step(kernel: SumoKernel, writer: TrajectoryWriter, st, mask) -> None:
    """Log one platoon's step: every member, or those of ``mask`` (by 1-based index)."""
    if mask is None:
        edges, lanes = kernel.read_location(st.ids)
        writer.append(log_columns(st) | {"edge": edges, "lane": lanes})
    else:
        rows = np.flatnonzero(mask[st.index - 1])
        if rows.size:
            edges, lanes = kernel.read_location(st.ids[rows])
            writer.append(log_columns(st, rows) | {"edge": edges, "lane": lanes})


class _Terminated(Exception):
    """SIGTERM received during a run (a cluster or a sweep cancelling it)."""


def _raise_terminated(signum, frame):
    raise _Terminated()


class PluginError(Exception):
    """An exception raised by a run hook (user plugin code) during a run."""

    def __init__(self, hook, exc: BaseException):
        self.hook, self.exc = hook, exc
        super().__init__(f"{type(hook).__name__}: {type(exc).__name__}: {exc}")


def _call_hooks(hooks, method: str, *args, passthrough=()) -> None:
    """Call ``method`` of every hook; wrap what they raise (but ``passthrough`` types, e.g. SUMO's errors)."""
    for h in hooks:
        try:
            getattr(h, method)(*args)
        except passthrough:
            raise
        except Exception as exc:
            raise PluginError(h, exc) from exc


def _step_platoons(kernel: SumoKernel, controllers, on_lost: str, faults: list):
    """One control step of every platoon; members SUMO no longer knows are handled per ``on_lost``.

    A member that vanishes without arriving (removed from outside, teleported away) makes the
    read fail; it is recorded in ``faults`` and, with ``on_lost = "continue"``, leaves its
    platoon (the one behind then follows the next one ahead) and the step is redone.
    """
    states = []
    for c in controllers:
        while True:
            try:
                states.append(c.step())
                break
            except kernel.errors:
                present = set(kernel.vehicle_ids())
                lost = [str(i) for i in c.members if i not in present]
                if not lost:
                    raise
                record_lost(faults, lost, kernel.time(), on_lost)
                c.drop(lost)
    return states


def lost_members(state, arrived, route_end: float, dt: float) -> list[str]:
    """Members SUMO reports as gone although they were not about to reach the route's end.

    SUMO lists a vehicle removed from outside (``vehicle.remove``) among the arrived
    ones; a real arrival had its front within one step (plus 1 m) of the route's end.
    """
    if state is None:
        return []
    gone = np.isin(state.ids, list(arrived))
    early = gone & (state.x + state.speed * dt * 2 + 1.0 < route_end)
    return [str(v) for v in state.ids[early]]


class VehicleLost(SumoError):
    """A platoon vehicle vanished from SUMO and ``on_vehicle_lost = "stop"``."""


def record_lost(faults: list, lost, time: float, on_lost: str) -> None:
    """Record platoon vehicles that left SUMO before their route's end; stop if so configured."""
    faults += [{"time": time, "kind": "vehicle_lost", "vehicle": v,
                "cause": f"platoon vehicle {v} left the simulation before its route's end"} for v in lost]
    if on_lost == "stop":
        raise VehicleLost(f"platoon vehicle(s) {', '.join(lost)} left the simulation before the route's end "
                          f"at t = {time:.2f} s")


def run_scenario(sc: dict, out_dir: Path, progress: bool = True, backend: str = "libsumo",
                 gui: bool = False, hooks=()) -> dict:
    """Run a validated scenario; write the run folder; return the summary dict.

    ``gui`` runs sumo-gui through traci (``backend`` is then ``"traci"``).  ``hooks`` are
    extra :class:`RunHook` instances for this run only (user plugin code); an exception in
    one stops the run cleanly with status ``plugin_error``.
    """
    if gui:
        backend = "traci"
    t_wall = wallclock.perf_counter()
    p = prepare(sc, out_dir)
    sim, pl = sc["simulation"], sc["platoon"]
    dt = float(sim["step_length"])
    end = float(sim["end"])
    log_every = int(sc["output"]["log_every"])
    write_json(p.out_dir / "scenario.json", {k: v for k, v in sc.items()})
    write_csv(p.out_dir / "profile.csv", _profile_frame(p.profile))

    hooks = [h() for h in RUN_HOOKS] + list(hooks)
    # called every step: only the hooks that do something after a step
    stepping = [h for h in hooks if type(h).after_step is not RunHook.after_step]
    kernel = SumoKernel(backend)
    cmd = merge_list_options(sumo_command(p) + [a for h in hooks for a in h.sumo_args(p)])
    if gui:
        cmd[0] = sumo_binary("sumo-gui")
        cmd += ["--start", "true", "--quit-on-end", "true"]
    controllers = [make_controller(kernel, sc, pp, dt) for pp in p.platoons]
    guarantees = [theorem.assess(p, c.options, pp) for c, pp in zip(controllers, p.platoons)]
    for g, pp in zip(guarantees, p.platoons):
        where = f"platoon '{pp.config['id']}': " if len(p.platoons) > 1 else ""
        for line in g.warnings:
            print(f"warning: {where}{line}", file=sys.stderr)
    status, cause = "completed", ""
    stats = [RunningStats(len(pp.ids)) for pp in p.platoons]
    collisions: list = []
    faults: list[dict] = []
    departed: set[str] = set()
    steps = 0
    log_masks = [_log_selection(sc, len(pp.ids)) for pp in p.platoons]
    logging = any(m is None or m.any() for m in log_masks)
    writer = TrajectoryWriter(p.out_dir, parquet=sc["output"]["parquet"], csv=sc["output"]["csv"],
                              categories={"mode": MODE_NAMES})
    bar = Progress(end, progress)
    n_members = sum(len(pp.ids) for pp in p.platoons)
    # a run folder that a hard kill leaves behind still says what happened
    write_json(p.out_dir / "summary.json", {"status": "running", "vehicles": n_members, "time_reached": 0.0})
    write_text(p.out_dir / "sumo_command.txt", shlex.join(cmd) + "\n")
    old_term = _install_sigterm()
    failure = None
    t_loop = cpu_loop = 0.0
    try:
        kernel.start(cmd)
        kernel.step()  # inserts the platoons at t = dt without moving them
        departed.update(kernel.departed_ids())  # background traffic departing at t = 0 counts too
        present = set(kernel.vehicle_ids())
        missing = [i for pp in p.platoons for i in pp.ids if i not in present]
        if missing:
            raise SumoError(f"SUMO did not insert {len(missing)} platoon vehicle(s), first {missing[0]}; see sumo.log")
        for c in controllers:
            c.attach()
        _call_hooks(hooks, "on_start", p, kernel, passthrough=kernel.errors)
        t_loop, cpu_loop = wallclock.perf_counter(), wallclock.process_time()
        while kernel.time() < end - 0.5 * dt:
            states = _step_platoons(kernel, controllers, sim["on_vehicle_lost"], faults)  # read, compute, apply
            if all(st is None for st in states):
                break
            log_now = logging and steps % log_every == 0
            for st, run_stats, mask in zip(states, stats, log_masks):
                if st is None:
                    continue
                run_stats.update(st.index - 1, st.headway, st.feedback.speed_error, st.feedback.accel, st.gap)
                if log_now:
                    _log_step(kernel, writer, st, mask)
            state = next(st for st in states if st is not None)
            kernel.step()
            steps += 1
            if stepping:
                _call_hooks(stepping, "after_step", p, kernel, state, passthrough=kernel.errors)
            new = kernel.collisions()
            if new:
                collisions += new
                if sim["on_collision"] == "stop":
                    status, cause = "collision", _describe_collision(new[0])
                    break
            departed.update(kernel.departed_ids())
            arrived = kernel.arrived_ids()
            if arrived:
                for st, pp in zip(states, p.platoons):
                    lost = lost_members(st, arrived, pp.geometry.length, dt)
                    if lost:
                        record_lost(faults, lost, kernel.time(), sim["on_vehicle_lost"])
                for c in controllers:
                    c.drop(arrived)
            bar.update(state.time)
    except KeyboardInterrupt:
        status, cause = "interrupted", "interrupted by the user (Ctrl-C)"
    except _Terminated:
        status, cause = "interrupted", "terminated (SIGTERM)"
    except PluginError as exc:
        import traceback

        status, cause = "plugin_error", f"at t = {_time_or_nan(kernel):.2f} s in {exc}"
        (p.out_dir / "plugin_error.txt").write_text("".join(traceback.format_exception(exc.exc)))
    except kernel.errors as exc:
        status, cause = "sumo_error", f"SUMO error at t = {_time_or_nan(kernel):.2f} s: {exc}"
    except VehicleLost as exc:
        status, cause = "vehicle_lost", str(exc)
    except SumoError as exc:
        status, cause = "sumo_error", str(exc)
    except Exception as exc:  # a bug or a hook's error: still leave a readable run folder, then re-raise
        status, cause, failure = "error", f"{type(exc).__name__}: {exc}", exc
    finally:
        t_loop = wallclock.perf_counter() - t_loop if t_loop else 0.0
        cpu_loop = wallclock.process_time() - cpu_loop if cpu_loop else 0.0
        time_reached = _time_or_nan(kernel)
        bar.close()
        writer.close()
        sumo_version = kernel.version()
        kernel.close()
        _restore_sigterm(old_term)

    frames = [st.frame(pp.ids) for st, pp in zip(stats, p.platoons)]
    import pandas as pd

    if len(frames) > 1:
        for f, pp in zip(frames, p.platoons):
            f.insert(0, "platoon", pp.config["id"])
    per_vehicle = pd.concat(frames, ignore_index=True)
    write_csv(p.out_dir / "vehicles.csv", per_vehicle)
    summary = RunningStats.summary(per_vehicle)
    members = {i for pp in p.platoons for i in pp.ids}
    summary.update({
        "status": status, "cause": cause, "vehicles": len(per_vehicle), "steps": steps,
        "time_end": steps * dt, "time_reached": time_reached, "step_length": dt,
        "time_headway": float(pl["time_headway"]),
        "collisions": len({(c.collider, c.victim) for c in collisions}),
        "platoon_collisions": len({(c.collider, c.victim) for c in collisions
                                   if c.collider in members or c.victim in members}),
        "collision_events": [c.__dict__ for c in collisions[:100]],
        "faults": faults[:100],
        "background_vehicles": len(departed - members),
        "profile_lipschitz": p.profile.lipschitz, "profile_v_min": p.profile.v_min,
        "sumo_version": sumo_version, "package_version": __version__,
        "sumo_command": portable_command(cmd, p.out_dir), "trajectory_rows": writer.rows_written,
        "loop_seconds": t_loop, "step_seconds": t_loop / steps if steps else None, "loop_cpu_seconds": cpu_loop,
    })
    if len(frames) > 1:
        summary["platoons"] = {pp.config["id"]: RunningStats.summary(f) | {
            "vehicles": len(pp.ids), "time_headway": pp.config["time_headway"]}
            for f, pp in zip(frames, p.platoons)}
    changes = [ch for c in controllers if c.watcher for ch in c.watcher.changes]
    if changes:
        write_csv(p.out_dir / "limit_changes.csv", pd.DataFrame([c.__dict__ for c in changes]))
        summary["limit_changes"] = [c.__dict__ for c in changes[:100]]
        rebuilt = [{"platoon": pp.config["id"], "time": t, "x": x, "v_desired": v}
                   for c, pp in zip(controllers, p.platoons) if c.watcher for t, prof in c.watcher.rebuilt
                   for x, v in zip(prof.knots_x, prof.knots_v)]
        write_csv(p.out_dir / "profile_changes.csv",  # detectors.PROFILE_CHANGES_CSV
                  pd.DataFrame(rebuilt, columns=["platoon", "time", "x", "v_desired"]))
    moves = [m.record() | {"platoon": pp.config["id"], "edge": pp.geometry.edges[m.edge_index]}
             for c, pp in zip(controllers, p.platoons) for m in c.lane_moves]
    if moves:
        summary["lane_moves"] = moves
    if any(pp.equilibrium for pp in p.platoons):
        summary["equilibrium"] = {pp.config["id"]: pp.equilibrium for pp in p.platoons if pp.equilibrium}
    capped = sum(c.capped_steps for c in controllers)
    if capped:
        summary["safety_capped_steps"] = capped
    summary["theorem"] = guarantees[0].as_dict() | {
        "observed": theorem.observed(p.out_dir, summary, guarantees[0])}
    if len(guarantees) > 1:
        summary["theorem_platoons"] = {pp.config["id"]: g.as_dict() for g, pp in zip(guarantees, p.platoons)}
    try:
        _call_hooks(hooks, "after_run", p, summary)
    except PluginError as exc:
        summary["status"], summary["cause"] = "plugin_error", f"after the run in {exc}"
    summary["wall_seconds"] = wallclock.perf_counter() - t_wall
    write_json(p.out_dir / "summary.json", summary)
    if failure is not None:
        raise failure
    return summary


def portable_command(cmd: list[str], out_dir: Path) -> list[str]:
    """The SUMO command with paths inside the run folder written relative to it.

    ``summary.json`` then does not depend on where the run folder lies; the exact
    command is in ``sumo_command.txt``.
    """
    roots = sorted({str(Path(out_dir)), str(Path(out_dir).resolve())}, key=len, reverse=True)

    def rel(arg: str) -> str:
        parts = arg.split(",")
        for root in roots:
            parts = ["./" + a[len(root) + 1:] if a.startswith(root + "/") else a for a in parts]
        return ",".join(parts)

    return [rel(a) for a in cmd]


def _time_or_nan(kernel: SumoKernel) -> float:
    try:
        return kernel.time()
    except Exception:
        return float("nan")


def _install_sigterm():
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_terminated)


def _restore_sigterm(old) -> None:
    import signal

    if old is not None:
        signal.signal(signal.SIGTERM, old)


def _describe_collision(c) -> str:
    return f"collision at t = {c.time:.2f} s: {c.collider} hit {c.victim} on lane {c.lane} at {c.pos:.2f} m"


def _profile_frame(profile: SpeedProfile):
    import pandas as pd

    return pd.DataFrame({"x": profile.knots_x, "v_desired": profile.knots_v})


# Modules that register run hooks (imported last: they import this module).
from . import detectors  # noqa: E402,F401

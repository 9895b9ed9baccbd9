"""A run's ``summary.json`` figures, and the files written with them (``vehicles.csv``, limit changes).

:func:`build_summary` reads a finished :class:`~sumo_platoon.sumo.run.Run`: its loop's statistics and
collisions, its fleet's platoons and its theorem assessment.  It talks to no SUMO: everything it needs was
gathered while the run went.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import __version__
from ...analysis.metrics import RunningStats
from ...analysis.safety import NO_DISTURBANCE, STRING_STABLE, STRING_UNSTABLE, safety_verdict, string_stability
from ...analysis.table import Table
from ...analysis.theorem import observed
from ...io.files import write_csv
from ...io.summary import Summary
from ..prepare.command import portable_command
from ..kernel import count_warnings
from ..prepare.inputs import Prepared


def build_summary(run, status: str, cause: str) -> Summary:
    """The run's figures for ``summary.json``; writes ``vehicles.csv`` and the limit-change files."""
    p, loop = run.p, run.loop
    dt = float(run.scenario.simulation.step_length)
    traffic = run.fleet.traffic
    several = len(p.platoons) > 1 or (traffic is not None and bool(p.platoons))
    frames = loop.until["vehicles"] if loop.until else loop.tables()
    if several:
        labels = [pp.config.id for pp in p.platoons] + (["automated"] if traffic is not None else [])
        frames = [Table({"platoon": np.full(len(f), label, dtype=object)} | f.columns)
                  for f, label in zip(frames, labels)]
    per_vehicle = Table.concat(frames)
    write_csv(p.out_dir / "vehicles.csv", per_vehicle)
    summary = Summary(**(RunningStats.summary(per_vehicle) if len(per_vehicle) else {}))
    members = {i for pp in p.platoons for i in pp.ids} | (traffic.ever if traffic is not None else set())
    first = p.reference
    pairs = {(c.collider, c.victim) for c in loop.collisions}
    summary.update({
        "status": status, "cause": cause, "law": run.scenario.law_name, **run.end_fields(), "vehicles": len(per_vehicle),
        "steps": loop.steps,
        "time_end": loop.steps * dt, "time_reached": loop.time_reached, "step_length": dt,
        "time_headway": float(first.config.time_headway),
        "collisions": len(pairs),
        "platoon_collisions": len({(a, b) for a, b in pairs if a in members or b in members}),
        "collision_events": [c.__dict__ for c in loop.collisions[:100]],
        "faults": run.faults[:100],
        "background_vehicles": len(loop.departed - members),
        "profile_lipschitz": first.profile.lipschitz, "profile_v_min": first.profile.v_min,
        "sumo_version": run.sumo_version, "package_version": __version__,
        "sumo_warnings": count_warnings(p.out_dir / "sumo.log"),
        "sumo_command": portable_command(run.cmd, p.out_dir), "trajectory_rows": run.log.writer.rows_written,
        "trajectory_sha256": dict(run.log.writer.digests),
        "loop_seconds": loop.t_loop, "step_seconds": loop.t_loop / loop.steps if loop.steps else None,
        "loop_cpu_seconds": loop.cpu_loop,
    })
    if len(p.platoons) > 1:
        summary.platoons = {pp.config.id: RunningStats.summary(f) | {
            "vehicles": len(pp.ids), "time_headway": pp.config.time_headway} for f, pp in zip(frames, p.platoons)}
    if traffic is not None:
        summary.automation = automation_figures(p.out_dir, traffic, frames[-1], loop, dt)
    if loop.until:
        summary.metrics_until = {"time": loop.until["time"], "reason": loop.until["reason"],
                                    "note": "per-vehicle figures, the theorem's observed figures and the detector "
                                            "checks cover the run up to the first collision of a platoon vehicle"}
    _add_outcomes(summary, p, [pl.outcome() for pl in run.fleet.platoons])
    if traffic is not None and traffic.law is not None and traffic.law.clipped:
        summary.law_clipped_steps = (summary.law_clipped_steps or 0) + traffic.law.clipped
    _add_safety(summary, loop, frames[:len(p.platoons)], [pp.config.id for pp in p.platoons])
    g = run.guarantees[0]
    summary.theorem = g.as_dict() | {"observed": observed(summary, g, run.log.deltas.table(), dt)}
    if several:
        summary.theorem_platoons = {pp.config.id: g.as_dict() for g, pp in zip(run.guarantees, p.platoons)}
    return summary


def _add_safety(summary: Summary, loop, frames, platoon_ids) -> None:
    """The safety measures (``safety``) and each scenario platoon's string stability (``string_stability``),
    up to the first collision of a controlled vehicle where there was one (as the per-vehicle figures)."""
    totals = loop.until["safety"] if loop.until else loop.safety.totals()
    strings = {}
    for pid, f in zip(platoon_ids, frames):
        if len(f) >= 2:
            strings[pid] = string_stability(f["max_spacing_error"], f["max_speed_error"])
    if strings:
        summary.string_stability = {pid: r.as_dict() for pid, r in strings.items()}
    verdicts = {r.verdict for r in strings.values()}
    string = STRING_UNSTABLE if STRING_UNSTABLE in verdicts else STRING_STABLE if STRING_STABLE in verdicts \
        else NO_DISTURBANCE if verdicts else None
    if string == STRING_UNSTABLE:
        worst = max(r.max_ratio for r in strings.values() if r.verdict == STRING_UNSTABLE)
        string += f" (a peak grows {worst:.2f}x from one member to the next)"
    summary.safety = {"verdict": safety_verdict(summary.platoon_collisions or 0, totals, string)} \
        | totals.as_dict() | {"rss": loop.safety.rss._asdict()}


def _add_outcomes(summary: dict, p: Prepared, outcomes) -> None:
    """Limit changes (and their files), lane moves, the equilibrium start and capped steps, where there are any."""
    changes = [ch for o in outcomes for ch in o.limit_changes]
    if changes:
        import pandas as pd

        write_csv(p.out_dir / "limit_changes.csv", pd.DataFrame([c.__dict__ for c in changes]))
        summary.limit_changes = [c.__dict__ for c in changes[:100]]
        rebuilt = [{"platoon": pp.config.id, "time": t, "x": x, "v_desired": v}
                   for o, pp in zip(outcomes, p.platoons) for t, prof in o.profiles_rebuilt
                   for x, v in zip(prof.knots_x, prof.knots_v)]
        write_csv(p.out_dir / "profile_changes.csv",  # detectors.PROFILE_CHANGES_CSV
                  pd.DataFrame(rebuilt, columns=["platoon", "time", "x", "v_desired"]))
    moves = [m.record() | {"platoon": pp.config.id, "edge": pp.geometry.edges[m.edge_index]}
             for o, pp in zip(outcomes, p.platoons) for m in o.lane_moves]
    if moves:
        summary.lane_moves = moves
    if any(pp.equilibrium for pp in p.platoons):
        summary.equilibrium = {pp.config.id: pp.equilibrium for pp in p.platoons if pp.equilibrium}
    capped = sum(o.capped_steps for o in outcomes)
    if capped:
        summary.safety_capped_steps = capped
    clipped = sum(o.law_clipped for o in outcomes)
    if clipped:
        summary.law_clipped_steps = clipped
    closures = [c.__dict__ | {"platoon": pp.config.id} for o, pp in zip(outcomes, p.platoons) for c in o.closures]
    if closures:
        summary.lane_closures = closures


def automation_figures(out_dir, traffic, table, loop, dt: float) -> dict:
    """What the automated vehicles did (``summary.json``'s ``automation``); writes ``platoons.csv`` (every
    join, split, refused join, enter and leave) and ``platoon_sizes.csv`` (each platoon of two or more, every
    second)."""
    from ...analysis.formation import lifetimes, size_counts

    ev = traffic.events
    write_csv(Path(out_dir) / "platoons.csv", Table.from_rows(
        [dict(zip(("time", "platoon", "vehicle", "event", "reason"), r)) for r in ev.rows],
        ["time", "platoon", "vehicle", "event", "reason"]))
    sizes = Table.from_rows([{"time": t, "platoon": pid, "size": n} for t, rows in ev.sizes for pid, n in rows],
                            ["time", "platoon", "size"])
    write_csv(Path(out_dir) / "platoon_sizes.csv", sizes)
    accel = Table.of(table)["min_accel"].astype(float) if len(table) else np.empty(0)
    life = lifetimes(sizes["time"], sizes["platoon"], sizes["size"])
    return {
        "vehicles": int(traffic.taken), "human_vehicles": int(traffic.humans),
        "time_headway": float(traffic.policy.time_headway), "head_headway": float(traffic.policy.head_headway),
        "max_size": int(traffic.policy.max_size),
        "cut_ins": int(ev.cut_ins), "refused_joins": int(ev.refused),
        "joins": sum(1 for r in ev.rows if r[3] == "join"), "splits": sum(1 for r in ev.rows if r[3] == "split"),
        "max_speed_over_limit": float(traffic.routes.max_overspeed),
        "hardest_braking": float(-np.nanmin(accel)) if accel.size and np.isfinite(accel).any() else None,
        "safety_capped_steps": int(traffic.driver.capped_steps),
        "catch_up_capped_steps": int(traffic.driver.speed_capped_steps),
        "platoon_sizes": size_counts(sizes["size"]), "largest_platoon": int(sizes["size"].max()) if len(sizes) else 1,
        "platoons_formed": int(len(life["platoon"])),
        "lifetime_median": float(np.median(life["lifetime"])) if len(life["platoon"]) else None,
    } | ({"v2v_degraded_steps": int(traffic.driver.degraded_steps)} if traffic.driver.v2v else {})

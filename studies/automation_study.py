#!/usr/bin/env python3
"""Automated vehicles in real traffic ([automation], issue 22), measured: a stream, mixed traffic, formation, A10KW.

    python studies/automation_study.py --out runs/automation [--workers N] [--seeds 10] \\
        [--parts stream,mixed,formation,theorem,a10kw] [--markdown-dir docs/generated] [--figure docs/img/x.png]

- **stream**: scenarios/workzone_stream.toml (every car automated, 1800 veh/h on the paper's road): per loop
  the passages inside platoons, their headways in units of T, and the flow inside platoons against 1/T.
- **mixed**: scenarios/motorway_mixed.toml (a 3-lane motorway, its right lane closed, a speed drop) at the
  shares 0, 0.1, 0.3, 0.5 and 1 of the cars, each with ``--seeds`` seeds (``automation.seed`` and
  ``simulation.seed`` both): collisions of any vehicle, cut-ins, the hardest braking, the largest speed above
  the lane's limit, SUMO's warnings.
- **formation**: the same runs' platoon sizes (platoon-seconds per size, ``platoon_sizes.csv``) and lifetimes
  (:func:`sumo_platoon.analysis.formation.lifetimes`), and the size cap.
- **theorem**: the stream's and the mixed runs' spacing errors e2 where the theorem's hypotheses are left: at
  a join (item 2's non-collision bound is about the initial state), right after a cut-in, and the member-steps
  within the saturated spacing law's linear region.
- **a10kw**: scenarios/a10kw_automation.toml (SUMO's A10KW with 30 % of its cars automated).

Each scenario's runs are one sweep (``studies/_study.py`` ``run_variants``: separate processes, ``--workers``
at a time); cases already run into ``--out`` are kept.  Each part writes ``automation-PART.csv`` and ``.md``
into ``--out``, and the Markdown into ``--markdown-dir`` too.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pandas as pd

from _study import ROOT, run_variants, summary_of
from sumo_platoon.analysis.formation import lifetimes, on_road, vehicles_by_size

STREAM = ROOT / "scenarios" / "workzone_stream.toml"
MIXED = ROOT / "scenarios" / "motorway_mixed.toml"
A10KW = ROOT / "scenarios" / "a10kw_automation.toml"
SHARES = (0.0, 0.1, 0.3, 0.5, 1.0)
PARTS = ("stream", "mixed", "formation", "theorem", "a10kw")
#: The run of the mixed traffic whose platoon sizes ``--figure`` draws.
FIGURE_RUN = (0.3, 1)


# --- what one run folder gives ----------------------------------------------------------------------
def collision_entries(run_dir: Path) -> int:
    """The collisions SUMO wrote into collisions.xml (every vehicle, every time it reported one)."""
    path = Path(run_dir) / "collisions.xml"
    return sum(1 for _ in ElementTree.parse(path).getroot().iter("collision")) if path.is_file() else 0


def run_figures(run_dir: Path) -> dict:
    """The figures of one run of automated traffic: its summary's and its collisions.xml's."""
    s = summary_of(run_dir)
    a = s["automation"]
    return {"status": s["status"], "collisions": int(s["collisions"]), "collision_entries": collision_entries(run_dir),
            "sumo_warnings": int(s["sumo_warnings"]), "automated": int(a["vehicles"]),
            "human": int(a["human_vehicles"]), "cut_ins": int(a["cut_ins"]),
            "hardest_braking": np.nan if a["hardest_braking"] is None else float(a["hardest_braking"]),
            "overspeed": float(a["max_speed_over_limit"]), "safety_capped": int(a["safety_capped_steps"]),
            "catch_up_capped": int(a["catch_up_capped_steps"]), "platoons_formed": int(a["platoons_formed"]),
            "largest_platoon": int(a["largest_platoon"]), "max_size": int(a["max_size"]),
            "refused_joins": int(a["refused_joins"]), "joins": int(a["joins"]), "splits": int(a["splits"]),
            "lifetime_median": np.nan if a["lifetime_median"] is None else float(a["lifetime_median"]),
            "wall_seconds": float(s.get("wall_seconds") or np.nan)}


def formation_of(run_dir: Path) -> dict:
    """One run's platoon sizes (platoon-seconds per size), lifetimes, and the share of its automated
    vehicles' time spent in a platoon of two or more."""
    sizes = pd.read_csv(Path(run_dir) / "platoon_sizes.csv")
    events = pd.read_csv(Path(run_dir) / "platoons.csv")
    life = lifetimes(sizes["time"], sizes["platoon"], sizes["size"])
    counts = sizes["size"].value_counts().to_dict()
    total = 0.0
    if not events.empty:   # the automated vehicles on the road, second by second
        seconds = np.arange(float(events["time"].min()), float(events["time"].max()) + 1.0)
        total = float(on_road(events["time"], events["event"], seconds).sum())
    _, _, vehicles = vehicles_by_size(sizes["time"], sizes["size"])
    return {"sizes": {int(k): int(v) for k, v in counts.items()}, "lifetimes": life["lifetime"],
            "largest_seen": int(sizes["size"].max()) if len(sizes) else 1,
            "vehicle_seconds": total, "vehicle_seconds_in_platoons": float(vehicles.sum())}


def theorem_figures(run_dir: Path) -> dict:
    """How far one run's automated vehicles were from the theorem's hypotheses: the spacing error
    e2 = x_ahead - x - T*v [m] of a vehicle when it joined a platoon and right after a cut-in (against the
    members' T), and the member-steps whose |e2| was within e0 = catch_up_speed/k, where the saturated spacing
    law is the paper's linear one."""
    from sumo_platoon.io.trajectories import read_trajectories

    s = summary_of(run_dir)
    a, th = s["automation"], s["theorem"]
    sc = json.loads((Path(run_dir) / "scenario.json").read_text(encoding="utf-8"))
    e0 = float(sc["automation"]["catch_up_speed"]) / float(sc["controller"]["spacing_gain"])
    T, head_T = float(a["time_headway"]), float(a["head_headway"])
    traj = read_trajectories(run_dir, ["time", "vehicle", "index", "speed", "e2"])
    traj["time"] = traj["time"].round(6)
    events = pd.read_csv(Path(run_dir) / "platoons.csv")
    events["time"] = events["time"].round(6)

    def at(rows):
        return rows[["time", "vehicle"]].merge(traj, on=["time", "vehicle"], how="left")

    joined = at(events[events["event"] == "join"])
    cut = at(events[events["reason"] == "cut-in"])
    # a head's e2 is against head_headway, NaN when it is farther than that (then e2 against T is above T*v)
    cut_e2 = cut["e2"] + (head_T - T) * cut["speed"]
    members = traj[traj["index"] > 1]["e2"].abs()
    return {"lipschitz": float(th["lipschitz"]), "T": T, "bound": float(th["noncollision_bound"]), "e0": e0,
            "join_e2": joined["e2"].to_numpy(float), "cut_in_e2": cut_e2.to_numpy(float),
            "member_steps": int(members.size), "linear_steps": int((members <= e0).sum())}


def theorem_table(groups: dict) -> pd.DataFrame:
    """One row per group (a scenario, a share) from its runs' :func:`theorem_figures`, pooled."""
    out = []
    for name, runs in groups.items():
        joins = np.concatenate([r["join_e2"] for r in runs])
        cuts = np.concatenate([r["cut_in_e2"] for r in runs])
        near = cuts[np.isfinite(cuts)]
        bound = min(r["bound"] for r in runs)
        steps = sum(r["member_steps"] for r in runs)
        out.append({"runs": name, "M": max(r["lipschitz"] for r in runs), "inv_T": 1 / runs[0]["T"], "bound": bound,
                    "e0": runs[0]["e0"], "joins": joins.size,
                    "join_median": np.median(joins) if joins.size else np.nan,
                    "join_min": joins.min() if joins.size else np.nan,
                    "join_max": joins.max() if joins.size else np.nan,
                    "joins_beyond": float(np.mean(np.abs(joins) > bound)) if joins.size else np.nan,
                    # a NaN is a head farther than its own headway: e2 against T above (head_T - T)*v > 0
                    "cut_ins": cuts.size, "cut_ins_near": float(near.size / cuts.size) if cuts.size else np.nan,
                    "cut_in_median": np.median(near) if near.size else np.nan,
                    "cut_in_min": near.min() if near.size else np.nan,
                    "cut_ins_beyond": float((near < -bound).sum() / cuts.size) if cuts.size else np.nan,
                    "linear": sum(r["linear_steps"] for r in runs) / steps if steps else np.nan})
    return pd.DataFrame(out)


# --- the tables --------------------------------------------------------------------------------------
def per_share(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per share: sums (collisions, warnings), medians and maxima over the seeds."""
    out = []
    for share, g in rows.groupby("share", sort=True):
        out.append({"share": share, "runs": len(g), "completed": int((g["status"] == "completed").sum()),
                    "automated": g["automated"].median(), "human": g["human"].median(),
                    "collisions": int(g["collisions"].sum()), "collision_entries": int(g["collision_entries"].sum()),
                    "sumo_warnings": int(g["sumo_warnings"].sum()),
                    "cut_ins_median": g["cut_ins"].median(), "cut_ins_max": int(g["cut_ins"].max()),
                    "braking_median": g["hardest_braking"].median(), "braking_max": g["hardest_braking"].max(),
                    "overspeed_median": g["overspeed"].median(), "overspeed_max": g["overspeed"].max(),
                    "safety_capped_median": g["safety_capped"].median()})
    return pd.DataFrame(out)


def formation_table(share_runs: dict) -> pd.DataFrame:
    """One row per share from the runs' :func:`formation_of` (pooled over seeds) and :func:`run_figures`."""
    out = []
    for share, runs in sorted(share_runs.items()):
        sizes: dict[int, int] = {}
        for f, _ in runs:
            for k, v in f["sizes"].items():
                sizes[k] = sizes.get(k, 0) + v
        life = np.concatenate([f["lifetimes"] for f, _ in runs]) if runs else np.empty(0)
        total = sum(f["vehicle_seconds"] for f, _ in runs)
        cap = max(r["max_size"] for _, r in runs)
        largest = max(max(r["largest_platoon"], f["largest_seen"]) for f, r in runs)
        row = {"share": share, "platoon_seconds": sum(sizes.values()), "platoons": int(life.size),
               "in_platoons": sum(f["vehicle_seconds_in_platoons"] for f, _ in runs) / total if total else np.nan,
               "lifetime_median": float(np.median(life)) if life.size else np.nan,
               "lifetime_p90": float(np.quantile(life, 0.9)) if life.size else np.nan,
               "lifetime_max": float(life.max()) if life.size else np.nan,
               "largest": largest, "cap": cap, "refused_joins": sum(r["refused_joins"] for _, r in runs),
               "cap_respected": largest <= cap}
        row |= {f"size_{k}": sizes.get(k, 0) for k in range(2, cap + 1)}
        out.append(row)
    return pd.DataFrame(out)


def _cell(v, fmt: str = "g") -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "-"
    return format(v, fmt)


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def stream_markdown(v: pd.DataFrame, fig: dict, T: float) -> str:
    loops = v[v["kind"] == "E1"]
    rows = [[str(r.detector), f"{r.x:.0f}", f"{r.v_desired:g}", str(int(r.vehicles)), _cell(r.flow, ".0f"),
             str(int(r.inside)),
             f"[{r.inside_headway_min / T:.3f}, {r.inside_headway_max / T:.3f}]" if r.inside else "-",
             _cell(r.inside_flow, ".0f"), f"{3600 / T:.0f}", _cell(100 * r.inside_flow_err, "+.2f") + " %",
             str(r.verdict)] for r in loops.itertuples()]
    table = _markdown(["loop", "x [m]", "v_d [m/s]", "vehicles", "flow over the run [veh/h]",
                       "passages inside platoons", "their headways [T]", "flow inside platoons [veh/h]",
                       "1/T [veh/h]", "error", "verdict"], rows)
    return table + (f"\n{fig['automated']} vehicles, all automated; {fig['platoons_formed']} platoons of two or "
                    f"more formed, the largest of {fig['largest_platoon']} (cap {fig['max_size']}); "
                    f"{fig['collisions']} collisions; {fig['sumo_warnings']} SUMO warnings.\n")


def mixed_markdown(t: pd.DataFrame, seeds: int) -> str:
    rows = [[f"{r.share:g}", f"{r.completed} of {r.runs}", f"{r.automated:.0f} / {r.human:.0f}",
             f"{r.collisions} ({r.collision_entries})", f"{r.cut_ins_median:g} ({r.cut_ins_max})",
             f"{_cell(r.braking_median, '.2f')} ({_cell(r.braking_max, '.2f')})",
             f"{r.overspeed_median:.2f} ({r.overspeed_max:.2f})", f"{r.safety_capped_median:g}",
             str(r.sumo_warnings)] for r in t.itertuples()]
    return _markdown(["share", "runs completed", "automated / human (median)",
                      "collisions, any vehicle (collisions.xml entries)", "cut-ins: median (max)",
                      "hardest braking [m/s^2]: median (max)", "speed above the lane's limit [m/s]: median (max)",
                      "vehicle-steps the safety cap acted (median)", "SUMO warnings"], rows) + \
        f"\n*{seeds} seeds per share; sums over the seeds where no median is given.*\n"


def formation_markdown(t: pd.DataFrame) -> str:
    cap = int(t["cap"].max())
    sizes = [f"size_{k}" for k in range(2, cap + 1)]
    size_rows = []
    for r in t.to_dict("records"):
        total = r["platoon_seconds"]
        size_rows.append([f"{r['share']:g}", str(total)] +
                         [f"{100 * r[c] / total:.0f} %" if total else "-" for c in sizes])
    a = _markdown(["share", "platoon-seconds"] + [c.split("_")[1] for c in sizes], size_rows)
    life_rows = [[f"{r.share:g}", str(r.platoons), _cell(100 * r.in_platoons, ".0f") + " %",
                  _cell(r.lifetime_median, ".0f"), _cell(r.lifetime_p90, ".0f"), _cell(r.lifetime_max, ".0f"),
                  f"{r.largest} (cap {r.cap})", str(r.refused_joins), "yes" if r.cap_respected else "**no**"]
                 for r in t.itertuples()]
    b = _markdown(["share", "platoons of two or more", "automated vehicle-time in a platoon",
                   "lifetime [s]: median", "90 %", "longest", "largest platoon", "joins the cap refused",
                   "cap respected"], life_rows)
    return ("Platoon-seconds of each size (the share of all platoon-seconds at that share of automated cars):\n\n"
            + a + "\nLifetimes of the platoons (from the first to the last second with two or more members):\n\n" + b)


def theorem_markdown(t: pd.DataFrame) -> str:
    def pct(v):
        return _cell(100 * v, ".0f") + " %"

    rows = [[str(r.runs), f"{r.M:.3g} ({r.inv_T:g})", f"{r.bound:.2f}", str(r.joins),
             f"{_cell(r.join_median, '.1f')} ({_cell(r.join_min, '.1f')}, {_cell(r.join_max, '.1f')})",
             pct(r.joins_beyond), str(r.cut_ins), pct(r.cut_ins_near),
             f"{_cell(r.cut_in_median, '.1f')} ({_cell(r.cut_in_min, '.1f')})",
             pct(r.cut_ins_beyond), f"{pct(r.linear)} (e0 = {r.e0:g} m)"] for r in t.itertuples()]
    return _markdown(["runs", "M [1/s] (1/T)", "item 2's bound [m]", "joins",
                      "e2 at a join [m]: median (min, max)", "joins beyond the bound", "cut-ins",
                      "of them closer than the head's headway", "their e2 [m]: median (min)",
                      "cut-ins beyond the bound",
                      "member-steps with \\|e2\\| <= e0"], rows)


def a10kw_markdown(fig: dict) -> str:
    rows = [("status", fig["status"]), ("vehicles automated / left to SUMO", f"{fig['automated']} / {fig['human']}"),
            ("collisions, any vehicle (collisions.xml entries)", f"{fig['collisions']} ({fig['collision_entries']})"),
            ("cut-ins", str(fig["cut_ins"])), ("hardest braking", f"{fig['hardest_braking']:.2f} m/s^2"),
            ("largest speed above the lane's limit", f"{fig['overspeed']:.2f} m/s"),
            ("platoons of two or more (largest, cap)", f"{fig['platoons_formed']} ({fig['largest_platoon']}, "
                                                       f"cap {fig['max_size']})"),
            ("joins / splits", f"{fig['joins']} / {fig['splits']}"),
            ("vehicle-steps the safety cap acted", str(fig["safety_capped"])),
            ("SUMO warnings", str(fig["sumo_warnings"])), ("wall time", f"{fig['wall_seconds']:.0f} s")]
    return _markdown(["", ""], [[a, b] for a, b in rows])


# --- the parts --------------------------------------------------------------------------------------
def only(folders: list, what: str) -> Path:
    if folders[0] is None:
        raise SystemExit(f"{what}: the run failed")
    return folders[0]


def stream_part(out: Path, workers) -> str:
    run = only(run_variants(STREAM, [{}], out, "stream", workers), "stream")
    T = float(summary_of(run)["automation"]["time_headway"])
    v = pd.read_csv(run / "validation.csv")
    v.to_csv(out / "automation-stream.csv", index=False)
    return stream_markdown(v, run_figures(run), T)


def mixed_runs(out: Path, seeds: int, workers) -> dict:
    """(share, seed) -> run folder of every mixed-traffic run."""
    keys = [(share, seed) for share in SHARES for seed in range(1, seeds + 1)]
    variants = [{"automation.share": share, "automation.seed": seed, "simulation.seed": seed} for share, seed in keys]
    folders = run_variants(MIXED, variants, out, "mixed", workers)
    failed = [k for k, f in zip(keys, folders) if f is None]
    if failed:
        raise SystemExit(f"mixed: {len(failed)} of {len(keys)} runs failed: {failed}")
    return dict(zip(keys, folders))


def mixed_part(runs: dict, out: Path, seeds: int) -> str:
    rows = pd.DataFrame([{"share": share, "seed": seed} | run_figures(f) for (share, seed), f in runs.items()])
    rows.to_csv(out / "automation-mixed-runs.csv", index=False)
    table = per_share(rows)
    table.to_csv(out / "automation-mixed.csv", index=False)
    return mixed_markdown(table, seeds)


def formation_part(runs: dict, out: Path) -> str:
    by_share: dict = {}
    for (share, _), f in runs.items():
        by_share.setdefault(share, []).append((formation_of(f), run_figures(f)))
    table = formation_table(by_share)
    table.to_csv(out / "automation-formation.csv", index=False)
    return formation_markdown(table)


def theorem_part(runs: dict, out: Path, workers) -> str:
    stream = only(run_variants(STREAM, [{}], out, "stream", workers), "stream")
    groups = {"stream": [theorem_figures(stream)]}
    for (share, _), f in sorted(runs.items()):
        if share > 0:
            groups.setdefault(f"mixed, share {share:g}", []).append(theorem_figures(f))
    table = theorem_table(groups)
    table.to_csv(out / "automation-theorem.csv", index=False)
    return theorem_markdown(table)


def a10kw_part(out: Path, workers) -> str:
    run = only(run_variants(A10KW, [{}], out, "a10kw", workers), "a10kw")
    fig = run_figures(run)
    (out / "automation-a10kw.json").write_text(json.dumps(fig, indent=1), encoding="utf-8")
    return a10kw_markdown(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="where the sweeps and tables go")
    ap.add_argument("--workers", type=int, default=None, help="cases at once (default: the cores)")
    ap.add_argument("--seeds", type=int, default=10, help="seeds per share of the mixed traffic (default 10)")
    ap.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated parts (default: {','.join(PARTS)})")
    ap.add_argument("--markdown-dir", type=Path, help="also write each part's table here as automation-PART.md")
    ap.add_argument("--figure", type=Path, help="the platoon sizes of the mixed run at share 0.3, seed 1, as PNG")
    args = ap.parse_args(argv)
    parts = args.parts.split(",")
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        ap.error(f"unknown part(s) {', '.join(unknown)}; known: {', '.join(PARTS)}")
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    runs = mixed_runs(out, args.seeds, args.workers) if {"mixed", "formation", "theorem"} & set(parts) or args.figure \
        else {}
    make = {"stream": lambda: stream_part(out, args.workers), "mixed": lambda: mixed_part(runs, out, args.seeds),
            "formation": lambda: formation_part(runs, out), "theorem": lambda: theorem_part(runs, out, args.workers),
            "a10kw": lambda: a10kw_part(out, args.workers)}
    for part in parts:
        text = make[part]()
        for folder in [out] + ([args.markdown_dir] if args.markdown_dir else []):
            folder.mkdir(parents=True, exist_ok=True)
            (folder / f"automation-{part}.md").write_text(text, encoding="utf-8")
        print(f"== {part}\n{text}", flush=True)
    if args.figure:
        draw_figure(runs[FIGURE_RUN], args.figure)
    return 0


def draw_figure(run_dir: Path, path: Path) -> None:
    """The platoon sizes of one run, as ``sumo-platoon plot`` draws them."""
    from sumo_platoon.report.plot import png_bytes, run_drawings
    from sumo_platoon.report.folder import RunFolder

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png_bytes(run_drawings(RunFolder(run_dir))["platoon_sizes"].make(), 120))
    print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(main())

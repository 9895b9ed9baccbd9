#!/usr/bin/env python3
"""Draw docs/img/architecture.svg: the package's layers, and one step of the fleet (needs matplotlib).

    python tools/architecture_figure.py [--out docs/img/architecture.svg] [--png /tmp/architecture.png]

Left: the layers, an arrow from a layer to one it imports.  Right: the stages of one ``Fleet.step()`` in order,
the data each hands to the next, where a vehicle joins the fleet (green) and where it leaves (red).
"""
from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PURE, SUMO, OTHER = "#dbe9f6", "#fde2c4", "#e8e8e8"
JOIN, LEAVE = "#2e7d32", "#c62828"

#: (name, what it holds, column, row): the layers, drawn top (uses) to bottom (used).
LAYERS = [
    ("cli", "sumo-platoon init / run / check / validate / export / diff / report / plot / compare / sweep", 0, 0),
    ("experiments", "compare, sweep: many runs, one child process each;\nreplica (SUMO's update in numpy)", -0.5, 1),
    ("report", "figures, report.html,\nfrom a run folder's files", 1, 1.5),
    ("sumo", "rooms as layers, each imports only those left of it:\nkernel < process < route < prepare < step < readouts < run < plugin",
     -0.5, 2),
    ("scenario", "schema: typed,\nfrozen tables", -1, 3),
    ("analysis", "metrics, predictions,\nvalidation, verdicts", 0, 3),
    ("io", "atomic files, trajectories,\ntyped summary.json", 1, 3),
    ("control", "law, options, estimate, delay, v_d(x), target curve, theorem, formation (pure numpy)", 0, 4),
]
#: (from, to): "from" imports "to".
USES = [("cli", "experiments"), ("cli", "report"), ("experiments", "sumo"), ("sumo", "scenario"), ("sumo", "analysis"),
        ("sumo", "io"), ("report", "analysis"), ("report", "io"), ("scenario", "control"), ("analysis", "control")]

#: One Fleet.step(), in order: (stage, what it does, what it hands on, colour).  The scenario's platoons and the
#: automated traffic go through the same stages; how a vehicle enters and how its links change differ.
STAGES = [
    ("members", "arrived leave, vanished are lost; departed taken over", "ids", SUMO),
    ("read", "every row: odometer, speed; lanes, leaders", "x, v", SUMO),
    ("road", "limits, closures, lane moves; routes and lanes", "v_d profiles, lane requests", SUMO),
    ("links", "platoons: fixed; traffic: joins and splits", "who follows whom", PURE),
    ("ahead", "the member ahead, or SUMO's vehicle ahead", "x_ahead, v_ahead", PURE),
    ("estimate", "sensor, predictor, V2V (state per vehicle)", "what the law sees", PURE),
    ("law", "v_d(x); the switched feedback (+ dv_d/dt)", "u, branch, e1, e2", PURE),
    ("actuator", "the law's limits, saturation and lag", "v + u dt", PURE),
    ("caps", "catch-up; safety cap of every row; lane moves", "commands", PURE),
    ("apply", "one setSpeed for every row; the models commit", "one StepState", SUMO),
]
AFTER = ("Loop: record, advance", "statistics, log; SUMO steps; hooks, collisions")
NEXT = "then the next step, from 1"

#: (stage it enters or leaves at, text): where vehicles join and leave.
JOINS = [
    (0, "a scenario's platoon: SUMO inserts it,\nFleet.attach takes it over (before step 1)"),
    (0, "[automation]: taken over at departure,\nthen linked into a platoon (formation)"),
    (0, "a user's script:\nAttachedPlatoon.join (between steps)"),
]
LEAVES = [
    (0, "arrived at the route's end: it leaves;\nvanished before it: lost (on_lost)"),
    (0, "[automation]: arrived, teleport, vanished;\na split starts a platoon of its own"),
    (1, "unknown to SUMO when read:\narrived or lost, by the same rule"),
    (len(STAGES), "released to SUMO's model:\nFleet.release (between steps)"),
]


def _box(ax, x, y, w, h, colour):
    from matplotlib.patches import FancyBboxPatch

    ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.004,rounding_size=0.015",
                                fc=colour, ec="#444444"))


def _arrow(ax, start, end, colour="#555555", lw=1.2, style="->", rad=0.0):
    ax.annotate("", xy=end, xytext=start, arrowprops={"arrowstyle": style, "color": colour, "lw": lw,
                                                      "shrinkA": 0, "shrinkB": 0,
                                                      "connectionstyle": f"arc3,rad={rad}"})


def draw_layers(ax) -> None:
    pos = {}
    for name, doc, col, row in LAYERS:
        x, y = 0.5 + 0.33 * col, 0.9 - 0.19 * row
        w = 0.56 if col == -0.5 else 0.31 if col or name == "analysis" else 0.9
        pos[name] = (x, y)
        colour = PURE if name in ("control", "analysis") else SUMO if name == "sumo" else OTHER
        _box(ax, x, y, w, 0.12, colour)
        ax.text(x, y + 0.028, name, ha="center", va="center", fontsize=11, weight="bold")
        ax.text(x, y - 0.022, doc, ha="center", va="center", fontsize=7.4)
    for a, b in USES:
        (xa, ya), (xb, yb) = pos[a], pos[b]
        _arrow(ax, (xa + (xb - xa) * 0.35, ya - 0.064), (xb, yb + 0.064))
    ax.text(0.5, 0.02, "an arrow points from a layer to one it imports; nothing imports upwards\n"
                       "blue: pure (no SUMO), orange: talks to SUMO", ha="center", fontsize=8, color="#333333")
    ax.set_title("the layers of sumo_platoon", fontsize=12)


def draw_step(bx) -> None:
    x, w, h, top, gap = 0.5, 0.34, 0.058, 0.915, 0.077
    ys = [top - k * gap for k in range(len(STAGES) + 1)]
    for k, (name, doc, out, colour) in enumerate(STAGES):
        y = ys[k]
        _box(bx, x, y, w, h, colour)
        bx.text(x, y + 0.012, f"{k + 1}. {name}", ha="center", va="center", fontsize=9, weight="bold")
        bx.text(x, y - 0.014, doc, ha="center", va="center", fontsize=6.8)
        _arrow(bx, (x, y - h / 2), (x, ys[k + 1] + h / 2))
        bx.text(x + 0.01, (y + ys[k + 1]) / 2, out, ha="left", va="center", fontsize=6.8, color="#1f4e79",
                style="italic")
    y = ys[-1]
    _box(bx, x, y, w, h, OTHER)
    bx.text(x, y + 0.015, AFTER[0], ha="center", va="center", fontsize=9.5, weight="bold")
    bx.text(x, y - 0.018, AFTER[1], ha="center", va="center", fontsize=7)
    bx.text(x, y - h / 2 - 0.018, NEXT, ha="center", va="center", fontsize=7.5, color="#666666", style="italic")
    _notes(bx, JOINS, ys, x - w / 2, x - w / 2 - 0.045, JOIN, "joins", into=True)
    _notes(bx, LEAVES, ys, x + w / 2, x + w / 2 + 0.045, LEAVE, "leaves", into=False)
    bx.text(0.5, 0.0, "Fleet.step() runs stages 1-10 once over every row, the scenario's platoons and the automated traffic;\n"
                      "sumo-platoon run and a script's attach_platoon step the same fleet\n"
                      "(orange: calls SUMO; stage 5 reads only the speeds and lengths of vehicles not in the fleet)",
            ha="center", fontsize=8, color="#333333")
    bx.set_title("one step of the fleet", fontsize=12)


def _notes(bx, notes, ys, edge, inner, colour, title, into: bool) -> None:
    """Notes beside the stages (their inner edge at ``inner``), each with an arrow into (joins) or out of (leaves)
    the stage it is at."""
    align = "right" if into else "left"
    bx.text(inner, 0.965, title, ha=align, va="center", fontsize=10, weight="bold", color=colour)
    at_members = [j for j, (stage, _) in enumerate(notes) if stage == 0]
    for j, (stage, text) in enumerate(notes):
        y_note = 0.885 - j * 0.13 if stage != len(STAGES) else ys[stage]
        bx.text(inner, y_note, text, ha=align, va="center", fontsize=7, color=colour, linespacing=1.15)
        # several arrows at the members stage: spread over its height, in the order of the notes
        y_stage = ys[stage] + (0.018 * (len(at_members) - 1) / 2 - 0.018 * j if stage == 0 else 0.0)
        a, b = ((inner + 0.005, y_note), (edge, y_stage)) if into else ((edge, y_stage), (inner - 0.005, y_note))
        _arrow(bx, a, b, colour=colour, lw=1.1)


def draw(out: Path, png: Path | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    matplotlib.rcParams["svg.hashsalt"] = "sumo_platoon"   # the same ids every time: the same file for the same figure

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(15.5, 7.6), gridspec_kw={"width_ratios": [1.2, 1.25]})
    for a in (ax, bx):
        a.set_xlim(0, 1)
        a.set_ylim(0, 1)
        a.axis("off")
    draw_layers(ax)
    draw_step(bx)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, metadata={"Date": None})
    if png is not None:
        fig.savefig(png, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "architecture.svg")
    ap.add_argument("--png", type=Path, help="also save a PNG copy here (to look at it)")
    args = ap.parse_args(argv)
    print(draw(args.out, args.png))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

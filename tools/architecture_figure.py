#!/usr/bin/env python3
"""Draw docs/img/architecture.svg: the package's layers and one step's data flow (needs matplotlib).

    python tools/architecture_figure.py [--out docs/img/architecture.svg]
"""
from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (name, what it holds, column, row): the layers, drawn top (uses) to bottom (used).
LAYERS = [
    ("cli", "sumo-platoon init / run / check / validate / report / plot / compare / sweep", 0, 0),
    ("experiments", "compare, sweep: many runs, one child process each", -0.5, 1),
    ("report", "figures, report.html,\nfrom a run folder's files", 1, 1.5),
    ("sumo", "kernel (the only libsumo/traci import), controller,\nrun loop, detectors, plugin", -0.5, 2),
    ("scenario", "schema, typed frozen tables", -1, 3),
    ("analysis", "metrics, target-curve prediction,\nvalidation, verdicts", 0, 3),
    ("io", "atomic files, trajectories, progress", 1, 3),
    ("control", "law, options, v_d(x), target curve, theorem (pure numpy)", 0, 4),
]
#: (from, to): "from" imports "to".
USES = [("cli", "experiments"), ("cli", "report"), ("experiments", "sumo"), ("sumo", "scenario"), ("sumo", "analysis"),
        ("sumo", "io"), ("report", "analysis"), ("report", "io"), ("scenario", "control"), ("analysis", "control")]
#: One controller step, in order.
STEP = [("members", "arrived leave,\nvanished are lost"), ("read", "odometer, speed\nx = depart + odometer"),
        ("compute", "v_d(x), who is ahead,\nswitched feedback, caps"), ("apply", "setSpeed(v + u dt)"),
        ("log, SUMO step", "statistics, trajectories;\nSUMO steps: collisions, hooks")]


def draw(out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 6.2), gridspec_kw={"width_ratios": [1.45, 1]})
    pos = {}
    for name, doc, col, row in LAYERS:
        x, y = 0.5 + 0.33 * col, 0.9 - 0.19 * row
        w = 0.55 if col == -0.5 else 0.3 if col or name == "analysis" else 0.86
        pos[name] = (x, y, w)
        color = "#dbe9f6" if name in ("control", "analysis") else "#fde2c4" if name == "sumo" else "#e8e8e8"
        ax.add_patch(FancyBboxPatch((x - w / 2, y - 0.06), w, 0.12, boxstyle="round,pad=0.005,rounding_size=0.02",
                                    fc=color, ec="#444444"))
        ax.text(x, y + 0.022, name, ha="center", va="center", fontsize=11, weight="bold")
        ax.text(x, y - 0.027, doc, ha="center", va="center", fontsize=7.2, wrap=True)
    for a, b in USES:
        xa, ya, _ = pos[a]
        xb, yb, _ = pos[b]
        ax.annotate("", xy=(xb, yb + 0.06), xytext=(xa + (xb - xa) * 0.35, ya - 0.06),
                    arrowprops={"arrowstyle": "->", "color": "#555555", "lw": 1.2})
    ax.text(0.5, 0.01, "an arrow points from a layer to one it imports; nothing imports upwards\n"
                       "blue: pure (no SUMO), orange: talks to SUMO", ha="center", fontsize=8, color="#333333")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.set_title("layers of sumo_platoon", fontsize=12)

    n = len(STEP)
    for k, (name, doc) in enumerate(STEP):
        y = 0.88 - k * 0.19
        color = "#fde2c4" if name in ("read", "apply", "log, SUMO step", "members") else "#dbe9f6"
        bx.add_patch(FancyBboxPatch((0.2, y - 0.065), 0.6, 0.13, boxstyle="round,pad=0.005,rounding_size=0.02",
                                    fc=color, ec="#444444"))
        bx.text(0.5, y + 0.03, f"{k + 1}. {name}", ha="center", va="center", fontsize=11, weight="bold")
        bx.text(0.5, y - 0.025, doc, ha="center", va="center", fontsize=8)
        if k + 1 < n:
            bx.annotate("", xy=(0.5, y - 0.19 + 0.065), xytext=(0.5, y - 0.065),
                        arrowprops={"arrowstyle": "->", "color": "#555555", "lw": 1.2})
    bx.annotate("", xy=(0.8, 0.88), xytext=(0.8, 0.88 - (n - 1) * 0.19),
                arrowprops={"arrowstyle": "->", "color": "#888888", "lw": 1.0, "connectionstyle": "arc3,rad=0.35"})
    bx.text(0.97, 0.5, "next step", rotation=90, va="center", fontsize=8, color="#666666")
    bx.text(0.5, 0.01, "steps 1-4: PlatoonController.step(), one per platoon\n"
                       "(the same call a user's script makes after attach_platoon)", ha="center", fontsize=8,
            color="#333333")
    bx.set_xlim(0, 1)
    bx.set_ylim(0, 1)
    bx.axis("off")
    bx.set_title("one step of the loop", fontsize=12)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, metadata={"Date": None})
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "architecture.svg")
    args = ap.parse_args(argv)
    print(draw(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""studies/automation_study.py's tables from hand-made figures (no SUMO): sums, medians and maxima over seeds,
platoon sizes pooled, the spacing errors against item 2's bound, and SUMO's collision file counted right."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "studies" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module   # the study imports its helpers as `_study`, as `python studies/NAME.py` finds them
    spec.loader.exec_module(module)
    return module


_load("_study")
study = _load("automation_study")


def seed_row(share, seed, **kw):
    base = {"share": share, "seed": seed, "status": "completed", "collisions": 0, "collision_entries": 0,
            "sumo_warnings": 0, "automated": 0, "human": 100, "cut_ins": 0, "hardest_braking": np.nan,
            "overspeed": 0.0, "safety_capped": 0}
    return base | kw


def test_per_share_sums_collisions_and_gives_medians_and_maxima_over_the_seeds():
    rows = pd.DataFrame([seed_row(0.0, 1), seed_row(0.0, 2),
                         seed_row(0.3, 1, automated=30, human=70, cut_ins=4, hardest_braking=3.0, overspeed=1.5,
                                  safety_capped=10, collisions=1, collision_entries=3, sumo_warnings=2),
                         seed_row(0.3, 2, automated=34, human=66, cut_ins=8, hardest_braking=4.5, overspeed=2.0,
                                  safety_capped=20, status="failed")])
    t = study.per_share(rows).set_index("share")
    assert t.loc[0.0, "runs"] == 2 and t.loc[0.0, "completed"] == 2 and np.isnan(t.loc[0.0, "braking_max"])
    r = t.loc[0.3]
    assert (r["runs"], r["completed"], r["collisions"], r["collision_entries"], r["sumo_warnings"]) == (2, 1, 1, 3, 2)
    assert (r["automated"], r["cut_ins_median"], r["cut_ins_max"]) == (32, 6, 8)
    assert (r["braking_median"], r["braking_max"], r["overspeed_max"], r["safety_capped_median"]) == (3.75, 4.5, 2.0, 15)
    text = study.mixed_markdown(study.per_share(rows), 2)
    assert "| 0.3 | 1 of 2 | 32 / 68 | 1 (3) | 6 (8) | 3.75 (4.50) | 1.75 (2.00) | 15 | 2 |" in text
    assert "| 0 | 2 of 2 | 0 / 100 | 0 (0) | 0 (0) | - (-) |" in text


def formation(sizes, lifetimes, total, inside):
    return {"sizes": sizes, "lifetimes": np.array(lifetimes, dtype=float), "largest_seen": max(sizes, default=1),
            "vehicle_seconds": total, "vehicle_seconds_in_platoons": inside}


def figures(largest, refused=0, cap=10):
    return {"max_size": cap, "largest_platoon": largest, "refused_joins": refused}


def test_formation_pools_the_seeds_of_a_share():
    runs = {0.5: [(formation({2: 10, 3: 5}, [4.0, 10.0], 100.0, 35.0), figures(3)),
                  (formation({2: 4, 10: 1}, [2.0], 60.0, 18.0), figures(10, refused=2))],
            0.0: [(formation({}, [], 0.0, 0.0), figures(1))]}
    t = study.formation_table(runs).set_index("share")
    r = t.loc[0.5]
    assert (r["platoon_seconds"], r["size_2"], r["size_3"], r["size_10"], r["size_5"]) == (20, 14, 5, 1, 0)
    assert (r["platoons"], r["lifetime_median"], r["lifetime_max"]) == (3, 4.0, 10.0)
    assert r["in_platoons"] == pytest.approx(53.0 / 160.0)
    assert (r["largest"], r["refused_joins"], r["cap_respected"]) == (10, 2, True)
    assert t.loc[0.0, "platoons"] == 0 and np.isnan(t.loc[0.0, "in_platoons"])
    over = study.formation_table({1.0: [(formation({2: 1, 11: 1}, [1.0], 10.0, 13.0), figures(11))]})
    assert not over.loc[0, "cap_respected"]
    assert "**no**" in study.formation_markdown(over)


def test_theorem_table_puts_joins_and_cut_ins_against_item_2s_bound():
    run = {"lipschitz": 0.02, "T": 1.0, "bound": 1.5, "e0": 2.0,
           "join_e2": np.array([0.5, 40.0, -3.0, 1.0]),
           # two heads behind the car that cut in, one farther than its own headway (NaN: e2 against T above 0)
           "cut_in_e2": np.array([-10.0, -1.0, np.nan]), "member_steps": 10, "linear_steps": 7}
    t = study.theorem_table({"s": [run]}).iloc[0]
    assert (t["joins"], t["join_min"], t["join_max"], t["join_median"]) == (4, -3.0, 40.0, 0.75)
    assert t["joins_beyond"] == 0.5                       # 40 and -3 are beyond 1.5
    assert (t["cut_ins"], t["cut_in_min"], t["cut_in_median"]) == (3, -10.0, -5.5)   # of the two that follow
    assert t["cut_ins_near"] == pytest.approx(2 / 3)
    assert t["cut_ins_beyond"] == pytest.approx(1 / 3)    # only -10 is closer than the bound
    assert t["linear"] == 0.7


def test_collisions_are_counted_from_the_elements_not_the_configuration_comment(tmp_path):
    # SUMO writes its configuration into a comment at the top, with options named <collision.action .../>
    (tmp_path / "collisions.xml").write_text(
        '<?xml version="1.0"?>\n<!-- <processing><collision.action value="warn"/>'
        '<collision.check-junctions value="true"/></processing> -->\n'
        '<collisions>\n  <collision time="1.0" collider="a" victim="b"/>\n'
        '  <collision time="1.1" collider="a" victim="b"/>\n</collisions>\n')
    assert study.collision_entries(tmp_path) == 2
    (tmp_path / "collisions.xml").write_text('<!-- <collision.action value="warn"/> -->\n<collisions/>\n')
    assert study.collision_entries(tmp_path) == 0

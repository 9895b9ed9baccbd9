"""Calibrating the human drivers: ``sumo-platoon calibrate STUDY.toml --out DIR`` (docs/capacity.md).

The HCM and the field data put a lane drop's queue discharge at 1,072 to
1,500 veh/h/lane.  SUMO's drivers, left at their defaults, discharge faster
or slower depending on the step length and the lane-change model.  This
command runs the study's road at share 0 (human drivers only) for every
point of ``[calibrate.grid]`` (vType attributes, each a list: every
combination, on top of the study's ``[human]``) and for SUMO's defaults, with
``[calibrate] seeds`` seeds each, through the same executor as the study.
``calibration.csv`` has one row per point: its attributes, the queue
discharge's mean and interval, the breakdown flow, whether the mean and the
whole interval lie in ``[calibrate] band`` and how far the mean is from
``target``.  The point nearest the target among those whose interval lies
in the band (else whose mean does) is printed as a ``[human]`` table to paste
into the study.  The SSM device and the emission meandata are off here: only the
discharge counts.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import pandas as pd

from ..analysis.capacity import mean_interval
from ..io.transaction import target_path
from ..scenario.study import HUMAN, Study, load_study
from .capacity import (CASES_CSV, StudyTables, case_specs, cases_frame, check_study_folder, plan_study,
                       run_specs)
from .sweep import dask_client, finished

CALIBRATION_CSV = "calibration.csv"
#: The point that stands for SUMO's defaults: no vType attribute set (but the emission class).
DEFAULTS = "SUMO defaults"


def grid_points(study: Study) -> list[dict]:
    """SUMO's defaults ({}), then the study's ``[human]`` with each combination of ``[calibrate.grid]``."""
    base = dict(study.vtypes.get(HUMAN, {}))
    names = list(study.grid)
    combos = [dict(zip(names, values)) for values in itertools.product(*(study.grid[n] for n in names))]
    return [{}] + [base | c for c in combos] if combos else [{}, base]


def calibration_frame(records: list[dict], points: list[dict], study: Study) -> pd.DataFrame:
    """One row per point: its attributes, the discharge's mean and interval, in the band or not, the distance."""
    c = study.calibrate
    names = sorted({k for p in points for k in p})
    rows = []
    for j, point in enumerate(points):
        got = [r for r in records if r.get("point") == j and finished(r)]
        d = mean_interval([r["measures"].get("discharge_vphpl", math.nan) for r in got], study.study.level)
        b = mean_interval([r["measures"].get("breakdown_vphpl", math.nan) for r in got], study.study.level)
        row = {"point": j, "vtype": DEFAULTS if not point else "grid"} | {n: point.get(n) for n in names}
        row |= {"seeds": d.n, "discharge_vphpl": d.mean, "discharge_vphpl_low": d.low,
                "discharge_vphpl_high": d.high, "breakdown_vphpl": b.mean,
                "in_band": bool(c.band[0] <= d.mean <= c.band[1]) if math.isfinite(d.mean) else False,
                "interval_in_band": bool(c.band[0] <= d.low and d.high <= c.band[1]) if math.isfinite(d.low)
                else False,
                "distance_vphpl": abs(d.mean - c.target) if math.isfinite(d.mean) else math.nan}
        rows.append(row)
    return pd.DataFrame(rows)


def best_point(frame: pd.DataFrame) -> pd.Series | None:
    """The grid point nearest the target among those whose whole interval lies in the band, else among those
    whose mean does (None: no point's mean is in the band)."""
    grid = frame[frame["vtype"] != DEFAULTS]
    for ok in (grid[grid["interval_in_band"]], grid[grid["in_band"]]):
        if not ok.empty:
            return ok.loc[ok["distance_vphpl"].idxmin()]
    return None


def human_table(row: pd.Series, names) -> str:
    """A point as the ``[human]`` table of a study file."""
    lines = ["[human]"]
    for n in names:
        v = row.get(n)
        if hasattr(v, "item"):   # a numpy scalar of the frame
            v = v.item()
        if v is not None and not (isinstance(v, float) and math.isnan(v)):
            lines.append(f'{n} = "{v}"' if isinstance(v, str) else f"{n} = {v!r}")
    return "\n".join(lines)


def run_calibration(study_file: str | Path, out_dir: str | Path, workers: int | None = None,
                    scheduler: str | None = None, progress: bool = True, warn=None) -> pd.DataFrame:
    """Run every grid point at share 0 (see the module); ``calibration.csv``'s frame."""
    out_dir = target_path(out_dir)
    study = load_study(study_file)
    quick = dataclasses.replace(study.measures, ssm=False, emissions=False)
    plan = plan_study(dataclasses.replace(study, measures=quick))
    for line in plan.warnings:
        (warn or (lambda text: None))(line)
    check_study_folder(out_dir)
    points = grid_points(study)
    seeds = [study.study.seed + k for k in range(study.calibrate.seeds)]
    specs = []
    for j, point in enumerate(points):
        for spec in case_specs(plan, out_dir, [(HUMAN, 0.0)], point, f"p{j:02d}-", seeds):
            specs.append(spec | {"index": len(specs), "point": j})
    frames = lambda records: {CASES_CSV: cases_frame(records),   # noqa: E731
                              CALIBRATION_CSV: calibration_frame(records, points, plan.study)}
    client = dask_client(scheduler) if scheduler else None
    try:
        tables: StudyTables = run_specs(plan, specs, out_dir, workers, client, progress, frames, label="calibrate")
    finally:
        if client is not None:
            client.close()
    return calibration_frame(list(tables.records.values()), points, plan.study)

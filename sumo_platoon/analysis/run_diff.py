"""Two runs side by side: where their tables and summaries differ, and by how much (no SUMO, no files).

``sumo-platoon diff RUN_A RUN_B`` reads two run folders and hands their tables
here: the trajectories, ``vehicles.csv``, ``validation.csv``, ``passages.csv``,
``detectors.csv`` and the summary's figures.  Rows are matched on the columns
that name them (:data:`KEYS`: time and vehicle for the trajectories), numbers
are compared as ``|a - b|``, text exactly, and a value missing in one run only
counts as an infinite difference.  What two runs of one scenario differ in by
nature (:data:`VOLATILE`: timings, paths, versions) is left out.

A column or a summary entry that only the second run has is a *gain* (a newer
version writes more): it is reported, not counted.  One that only the first run
has is a difference.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: Summary entries that differ between two runs of the same scenario by nature (timings, paths, versions), and
#: the trajectory files' SHA-256 (the trajectories themselves are compared, number by number).
VOLATILE = frozenset({"package_version", "sumo_version", "sumo_command", "wall_seconds", "loop_seconds",
                      "step_seconds", "loop_cpu_seconds", "stages", "trajectory_sha256"})
#: The tables compared, in order, each with the columns that name its rows.
KEYS = {
    "trajectories": ("time", "vehicle"),
    "vehicles.csv": ("vehicle",),
    "validation.csv": ("detector", "platoon"),
    "passages.csv": ("detector", "vehicle"),
    "detectors.csv": ("detector", "begin"),
}
#: The column whose values a table's differences are grouped by ("per vehicle"), the first one present.
LABELS = ("vehicle", "detector")


@dataclass(frozen=True)
class ColumnDifference:
    """The largest difference of one column (or one summary entry) between two runs."""

    column: str
    size: float       # largest |a - b|; inf where text differs or a value is missing in one run
    where: dict       # the key columns of the row where it is largest
    a: object         # the two values there
    b: object
    rows: int         # rows that differ at all


@dataclass(frozen=True)
class LabelDifference:
    """The largest difference over every column of the rows of one vehicle (or detector)."""

    label: str
    size: float
    column: str


@dataclass(frozen=True)
class TableDifference:
    """How one table (or the summary) of run A differs from run B's."""

    name: str
    rows: tuple[int, int]                        # rows (figures) in A and in B
    columns: tuple[ColumnDifference, ...] = ()   # columns that differ, largest first
    labels: tuple[LabelDifference, ...] = ()     # vehicles (detectors) that differ, largest first
    label: str | None = None                     # what ``labels`` are: "vehicle", "detector" or None
    problems: tuple[str, ...] = ()               # what keeps the two from matching row by row
    gained: tuple[str, ...] = ()                 # columns or entries only B has (not a difference)

    @property
    def largest(self) -> float:
        """The largest difference of the table (inf when it has a problem)."""
        if self.problems:
            return math.inf
        return max((c.size for c in self.columns), default=0.0)

    def beyond(self, tol: float) -> bool:
        """Whether the two differ by more than ``tol`` anywhere (or do not match at all)."""
        return bool(self.problems) or self.largest > tol


def _sizes(x: pd.Series, y: pd.Series) -> np.ndarray:
    """|x - y| row by row: 0 where both are missing, inf where one is or where text differs."""
    if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
        xv, yv = x.to_numpy(dtype=float, na_value=np.nan), y.to_numpy(dtype=float, na_value=np.nan)
        with np.errstate(invalid="ignore"):
            d = np.abs(xv - yv)
        d[(xv == yv) | (np.isnan(xv) & np.isnan(yv))] = 0.0   # equal infinities, both missing
        d[np.isnan(d)] = np.inf                                # one missing
        return d
    xs, ys = x.isna().to_numpy(), y.isna().to_numpy()
    same = (x.astype(str).to_numpy() == y.astype(str).to_numpy()) | (xs & ys)
    return np.where(same, 0.0, np.inf)


def _key_index(frame: pd.DataFrame, key) -> pd.MultiIndex:
    return pd.MultiIndex.from_arrays([frame[k].astype(str).to_numpy() for k in key])


def _aligned(a: pd.DataFrame, b: pd.DataFrame, key) -> tuple[pd.DataFrame, pd.DataFrame, list[str], tuple]:
    """The rows of A and B that name the same thing, in A's order; problems; the key used."""
    key = tuple(k for k in key if k in a.columns and k in b.columns)
    same_keys = len(a) == len(b) and all((_sizes(a[k], b[k]) == 0).all() for k in key)
    if same_keys or not key:
        n = min(len(a), len(b))
        problems = [] if len(a) == len(b) else [f"{len(a)} rows against {len(b)}"]
        return a.iloc[:n].reset_index(drop=True), b.iloc[:n].reset_index(drop=True), problems, key
    ia, ib = _key_index(a, key), _key_index(b, key)
    if not (ia.is_unique and ib.is_unique):   # rows not named uniquely: matched by position
        return _aligned(a, b, ())[:3] + (key,)
    common = ia.intersection(ib, sort=False)
    problems = []
    if len(common) < len(ia):
        problems.append(f"{len(ia) - len(common)} rows only in A")
    if len(common) < len(ib):
        problems.append(f"{len(ib) - len(common)} rows only in B")
    pa, pb = ia.get_indexer(common), ib.get_indexer(common)
    return a.iloc[pa].reset_index(drop=True), b.iloc[pb].reset_index(drop=True), problems, key


def _plain(value):
    """A value of a frame as a plain Python one (for printing)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return value.item() if isinstance(value, np.generic) else value


def table_difference(name: str, a: pd.DataFrame, b: pd.DataFrame, key=None) -> TableDifference:
    """Where table ``b`` differs from table ``a``: per column and per vehicle (or detector), largest first.

    ``key`` names the columns that identify a row (default: :data:`KEYS` of
    ``name``); rows are matched on them, or by position when they are not
    unique.  Columns only in ``a`` are a problem, columns only in ``b`` a gain.
    """
    key = KEYS.get(name, ()) if key is None else tuple(key)
    gained = tuple(c for c in b.columns if c not in a.columns)
    problems = [f"columns only in A: {', '.join(c for c in a.columns if c not in b.columns)}"] \
        if set(a.columns) - set(b.columns) else []
    a2, b2, misaligned, key = _aligned(a, b, key)
    problems += misaligned
    shared = [c for c in a.columns if c in b.columns]
    sizes = {c: _sizes(a2[c], b2[c]) for c in shared}
    columns = []
    for c, d in sizes.items():
        if d.size and d.max() > 0:
            i = int(np.argmax(d))
            columns.append(ColumnDifference(c, float(d[i]), {k: _plain(a2[k].iloc[i]) for k in key},
                                            _plain(a2[c].iloc[i]), _plain(b2[c].iloc[i]), int((d > 0).sum())))
    columns.sort(key=lambda c: -c.size)
    label = next((c for c in LABELS if c in shared), None)
    labels = _by_label(a2[label], sizes) if label and columns else ()
    return TableDifference(name, (len(a), len(b)), tuple(columns), labels, label, tuple(problems), gained)


def _by_label(labels: pd.Series, sizes: dict) -> tuple[LabelDifference, ...]:
    """The largest difference of every label's rows and the column it is in, largest first."""
    names = list(sizes)
    stack = np.column_stack([sizes[c] for c in names])
    worst = stack.max(axis=1)
    frame = pd.DataFrame({"label": labels.astype(str).to_numpy(), "size": worst, "column": stack.argmax(axis=1)})
    frame = frame[frame["size"] > 0]
    top = frame.loc[frame.groupby("label", sort=False)["size"].idxmax()].sort_values("size", ascending=False,
                                                                                     kind="stable")
    return tuple(LabelDifference(r.label, float(r.size), names[r.column]) for r in top.itertuples())


def summary_figures(summary, prefix: str = ""):
    """A summary flattened into ``(dotted name, value)`` pairs, the :data:`VOLATILE` entries left out."""
    if isinstance(summary, dict):
        for k, v in summary.items():
            if k not in VOLATILE:
                yield from summary_figures(v, f"{prefix}{k}.")
    elif isinstance(summary, list):
        for i, v in enumerate(summary):
            yield from summary_figures(v, f"{prefix}{i}.")
    else:
        yield prefix[:-1], summary


def _figure_size(a, b) -> float:
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b))
    if numbers:
        return float(_sizes(pd.Series([a], dtype=float), pd.Series([b], dtype=float))[0])
    return 0.0 if a == b else math.inf


def summary_difference(a: dict, b: dict) -> TableDifference:
    """Where summary ``b`` differs from summary ``a``, figure by figure (numbers as |a - b|, the rest exactly)."""
    fa, fb = dict(summary_figures(a)), dict(summary_figures(b))
    columns = [ColumnDifference(k, _figure_size(fa[k], fb.get(k)) if k in fb else math.inf, {}, fa[k],
                                fb.get(k, "<missing>"), 1) for k in fa]
    columns = sorted((c for c in columns if c.size > 0), key=lambda c: -c.size)
    return TableDifference("summary", (len(fa), len(fb)), tuple(columns),
                           gained=tuple(k for k in fb if k not in fa))


def run_difference(a: dict, b: dict) -> list[TableDifference]:
    """Every table of two runs compared: ``a`` and ``b`` map a table's name (:data:`KEYS`, ``"summary"``) to
    its frame (the summary: its dict); a table neither run has is left out, one only one has is a problem."""
    out = []
    for name in [*KEYS, "summary"]:
        ta, tb = a.get(name), b.get(name)
        if ta is None and tb is None:
            continue
        if ta is None or tb is None:
            rows = (0, len(tb)) if ta is None else (len(ta), 0)
            out.append(TableDifference(name, rows, problems=(f"only in {'B' if ta is None else 'A'}",)))
        elif name == "summary":
            out.append(summary_difference(ta, tb))
        else:
            out.append(table_difference(name, ta, tb))
    return out


# --- as text ---------------------------------------------------------------------------------------
def _cell(value, width: int = 40) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    text = "-" if value is None else str(value)
    return text if len(text) <= width else text[:width - 3] + "..."


def _aligned_rows(rows: list[list[str]], indent: str) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [indent + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def format_table_difference(d: TableDifference, tol: float = 0.0, top: int = 5) -> list[str]:
    """A few lines on one table: its largest differences per column and per vehicle (at most ``top`` each)."""
    what = "figures" if d.name == "summary" else "rows"
    rows = f"{d.rows[0]} {what}" if d.rows[0] == d.rows[1] else f"{d.rows[0]} against {d.rows[1]} {what}"
    head = f"  {d.name} ({rows}): " if any(d.rows) else f"  {d.name}: "
    lines = []
    if d.problems:
        head += "; ".join(d.problems)
    elif not d.columns:
        head += "identical"
    else:
        head += f"max |diff| {d.largest:.3g} in {d.columns[0].column}" + ("" if d.beyond(tol) else f", within {tol:g}")
    lines.append(head)
    if d.gained:
        lines.append(f"    B gains {', '.join(d.gained)}")
    if d.columns:
        key = list(d.columns[0].where)
        summary = d.name == "summary"
        table = [["figure" if summary else "column", "max |diff|", *([] if summary else ["rows differing"]), *key,
                  "A", "B"]]
        table += [[c.column, f"{c.size:.3g}", *([] if summary else [str(c.rows)]),
                   *(_cell(c.where.get(k)) for k in key), _cell(c.a), _cell(c.b)] for c in d.columns[:top]]
        lines += _aligned_rows(table, "    ")
        if len(d.columns) > top:
            lines.append(f"    ... and {len(d.columns) - top} more {'figures' if summary else 'columns'}")
    if len(d.labels) > 0:
        table = [[d.label, "max |diff|", "column"]]
        table += [[lab.label, f"{lab.size:.3g}", lab.column] for lab in d.labels[:top]]
        lines += _aligned_rows(table, "    ")
        if len(d.labels) > top:
            lines.append(f"    ... and {len(d.labels) - top} more {d.label}s")
    return lines


def format_run_difference(diffs: list[TableDifference], tol: float = 0.0, top: int = 5) -> str:
    """The lines of :func:`format_table_difference` for every table, and a last line: same or not."""
    lines = [line for d in diffs for line in format_table_difference(d, tol, top)]
    beyond = [d.name for d in diffs if d.beyond(tol)]
    lines.append(f"  differ beyond {tol:g}: {', '.join(beyond)}" if beyond else
                 ("  identical" if all(not d.columns and not d.problems for d in diffs) else f"  within {tol:g}"))
    return "\n".join(lines)

"""A small column table: the run folder's tables (vehicles, detectors, validation) without pandas.

A default run writes and checks a handful of small tables.  pandas would
cost 0.4-0.6 s to import and 40 MiB of memory, more than everything else
after the loop, so these tables are plain numpy columns: :class:`Table`
filters, stacks and reads rows, and :meth:`Table.to_frame` hands one to
pandas when a user wants it.  Anything with ``items()`` of equal-length
columns (a dict, a DataFrame) becomes a Table with :meth:`Table.of`.
"""
from __future__ import annotations

import numpy as np


class Table:
    """Named columns of equal length (numpy arrays), in order."""

    def __init__(self, columns=None):
        self.columns = {str(k): np.asarray(v) for k, v in (columns or {}).items()}
        lengths = {len(v) for v in self.columns.values()}
        if len(lengths) > 1:
            raise ValueError(f"columns of unequal length: {sorted(lengths)}")

    @classmethod
    def of(cls, table) -> "Table":
        """``table`` as a Table: a Table itself, or a mapping / DataFrame of columns."""
        return table if isinstance(table, cls) else cls(dict(table.items()))

    @classmethod
    def from_rows(cls, rows: list[dict], names) -> "Table":
        """One row per dict, with the columns ``names``; a key a row lacks is NaN there."""
        return cls({c: _column([r.get(c, np.nan) for r in rows]) for c in names})

    @classmethod
    def concat(cls, tables, names=None) -> "Table":
        """The rows of every table one after another (``names``: the columns of an empty result)."""
        tables = [t for t in tables]
        if not tables:
            return cls({c: np.empty(0) for c in (names or ())})
        return cls({c: np.concatenate([t[c] for t in tables]) for c in tables[0].names})

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def __len__(self) -> int:
        """The number of rows."""
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __contains__(self, name) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __setitem__(self, name: str, values) -> None:
        values = np.asarray(values)
        self.columns[name] = np.broadcast_to(values, (len(self),)).copy() if values.ndim == 0 else values

    def items(self):
        return self.columns.items()

    def where(self, mask) -> "Table":
        """The rows where ``mask`` (booleans or row positions) selects them."""
        return Table({c: v[mask] for c, v in self.columns.items()})

    def row(self, i: int) -> dict:
        """Row ``i`` as ``{column: value}``."""
        return {c: v[i] for c, v in self.columns.items()}

    def to_frame(self):
        """The table as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.columns)


def isin(values, members) -> np.ndarray:
    """``np.isin`` for the few hundred values of a run's tables, by a set: numpy's first ``isin``
    imports ``numpy.ma`` (50 ms)."""
    members = set(members)
    return np.fromiter(map(members.__contains__, values), bool, len(values))


def _column(values: list) -> np.ndarray:
    """A column from row values, typed as pandas types it: booleans as bool, whole numbers as int,
    numbers with a float or a missing value (None) among them as float, anything else as objects."""
    if not values:
        return np.empty(0)
    if all(isinstance(v, (bool, np.bool_)) for v in values):
        return np.array(values, dtype=bool)
    numbers = [v for v in values if v is not None]
    if numbers and all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
                       for v in numbers):
        if len(numbers) < len(values):
            return np.array([np.nan if v is None else v for v in values], dtype=float)
        return np.array(values)
    return np.array(values, dtype=object)

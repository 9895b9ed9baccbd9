"""A one-line progress bar on stderr, for a run's steps and a sweep's cases."""
from __future__ import annotations

import sys


class Progress:
    """``label [#########................]  36%  text``, redrawn in place; only on a terminal.

    :meth:`show` redraws when the bar's percentage changes (it may be called
    every step at no cost) or when ``force`` is given.
    """

    WIDTH = 25

    def __init__(self, label: str, enabled: bool = True, stream=None):
        self.label = label
        self._stream = stream   # None: sys.stderr at the time of writing (it may be swapped during a run)
        self.enabled = enabled and (stream or sys.stderr).isatty()
        self._last = -1

    def show(self, fraction: float, text: str = "", force: bool = False) -> None:
        if not self.enabled:
            return
        pct = int(100 * min(max(fraction, 0.0), 1.0))
        if pct == self._last and not force:
            return
        self._last = pct
        n = self.WIDTH * pct // 100
        stream = self._stream or sys.stderr
        stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.WIDTH - n)}] {pct:3d}%  {text}")
        stream.flush()

    def close(self) -> None:
        if self.enabled:
            stream = self._stream or sys.stderr
            stream.write("\n")
            stream.flush()

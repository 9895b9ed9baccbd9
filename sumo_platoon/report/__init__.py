"""The report layer: a run folder's figures and its one HTML page, read from the folder's files.

- :mod:`.folder`   what a page needs from a run folder, read once through :mod:`sumo_platoon.io`
- :mod:`.figures`  the figures, each a function of frames returning a matplotlib Figure
- :mod:`.plot`     ``sumo-platoon plot``: the figures as PNG files
- :mod:`.page`     ``sumo-platoon report``: ``report.html``, self-contained
"""

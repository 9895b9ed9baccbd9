"""What SUMO and the run leave in a run folder, read back.

- :mod:`.detectors`  SUMO's E1/E2 detectors: placement, their outputs parsed, the run folder's validation
- :mod:`.contents`   what a run folder holds: every file, column and ``summary.json`` entry, declared once
- :mod:`.capacity`   a capacity case's SUMO outputs read: intervals, queue, trips, SSM conflicts, emissions
"""

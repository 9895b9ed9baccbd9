"""Runs in processes of their own (libsumo allows one simulation per process).

- :mod:`.child`        one run in a child process, its result read back (compare, sweeps; the child's side is
                       :mod:`sumo_platoon.sumo.run.child_entry`)
- :mod:`.isolate`      SUMO's part of a run in a forked process the command supervises (signals act in every phase)
"""

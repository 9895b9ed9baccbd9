"""Test code: hold a command at one function, so that a test can signal it exactly there (tests/test_fault_matrix.py).

Python imports this module at start-up when its folder is on PYTHONPATH.  It does nothing unless
``SUMO_PLATOON_PAUSE`` names a function as ``module:qualname``.  Then, at the first call of that
function in a process, the process writes its pid to the file ``SUMO_PLATOON_PAUSE_MARK`` and waits
until ``MARK.go`` exists (60 s at most) before it goes on.  A signal that comes while it waits is
handled as the command handles it there.
"""
import os

TARGET = os.environ.get("SUMO_PLATOON_PAUSE")

if TARGET:
    import functools
    import importlib.abc
    import importlib.util
    import sys
    import time

    MODULE, _, QUALNAME = TARGET.partition(":")
    MARK = os.environ["SUMO_PLATOON_PAUSE_MARK"]

    def _paused(function):
        calls = []

        @functools.wraps(function)
        def paused(*args, **kwargs):
            if not calls:
                calls.append(True)
                with open(MARK + ".tmp", "w") as f:
                    f.write(str(os.getpid()))
                os.replace(MARK + ".tmp", MARK)
                deadline = time.monotonic() + 60.0
                while not os.path.exists(MARK + ".go") and time.monotonic() < deadline:
                    time.sleep(0.01)
            return function(*args, **kwargs)

        return paused

    def _patch(module) -> None:
        owner = module
        *path, name = QUALNAME.split(".")
        for part in path:
            owner = getattr(owner, part)
        setattr(owner, name, _paused(getattr(owner, name)))

    class _Finder(importlib.abc.MetaPathFinder):
        """Patches the target function as soon as its module has been executed."""

        def find_spec(self, fullname, path, target=None):
            if fullname != MODULE:
                return None
            sys.meta_path.remove(self)
            spec = importlib.util.find_spec(fullname)
            run = spec.loader.exec_module

            def exec_module(module):
                run(module)
                _patch(module)

            spec.loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, _Finder())

"""Test code: hold a command at one function, so that a test can signal it exactly there.

Python imports this module at start-up when its folder is on PYTHONPATH.  It does nothing unless
``SUMO_PLATOON_PAUSE`` names a function as ``module:qualname``.  Then, at the ``SUMO_PLATOON_PAUSE_AT``-th
call of that function in a process (the first when it is not set), the process writes its pid to the file
``SUMO_PLATOON_PAUSE_MARK`` and holds there until one of these happens:

- a SIGINT or SIGTERM reaches the process.  Python runs the command's own handler (in the main thread),
  as it would have there: in the main thread a handler that raises ends the hold with its exception, one
  that notes the signal lets the function go on.  Every handler the process installs is wrapped to say
  that it ran.  So a test sends its signal once the mark exists, and needs no guess of how long the
  signal takes to arrive (through a parent that passes it on, say);
- the file ``MARK.go`` exists (a test that wants the function to go on without a signal);
- 120 s have passed (a test that failed leaves no process held for ever).

With ``SUMO_PLATOON_PAUSE_ARGV`` set, only the calls in whose process's command line or arguments that text
appears count: one case of a sweep or a study, one model of a comparison.
"""
import os

TARGET = os.environ.get("SUMO_PLATOON_PAUSE")

if TARGET:
    import functools
    import importlib.abc
    import importlib.util
    import signal
    import sys
    import time

    MODULE, _, QUALNAME = TARGET.partition(":")
    MARK = os.environ["SUMO_PLATOON_PAUSE_MARK"]
    AT = int(os.environ.get("SUMO_PLATOON_PAUSE_AT", "1"))
    ONLY = os.environ.get("SUMO_PLATOON_PAUSE_ARGV", "")
    LONGEST_HOLD_S = 120.0

    #: Set by every SIGINT or SIGTERM handler of the process (wrapped below) before the handler runs.  A plain
    #: flag: a lock taken in a signal handler deadlocks when the signal lands while the same thread holds it.
    SIGNALLED = [False]
    _install, _look = signal.signal, signal.getsignal

    def _noting(handler):
        if not callable(handler):
            return handler

        def noted(signum, frame):
            SIGNALLED[0] = True
            return handler(signum, frame)

        noted.unwrapped = handler
        return noted

    def _signal(signum, handler):
        """``signal.signal`` with the handler wrapped; what it returns is what the code installed."""
        if signum in (signal.SIGINT, signal.SIGTERM):
            handler = _noting(handler)
        old = _install(signum, handler)
        return getattr(old, "unwrapped", old)

    def _getsignal(signum):
        old = _look(signum)
        return getattr(old, "unwrapped", old)

    signal.signal, signal.getsignal = _signal, _getsignal
    if _look(signal.SIGINT) is signal.default_int_handler:   # Python's own, installed before this module ran
        _signal(signal.SIGINT, signal.default_int_handler)

    def _hold() -> None:
        """Wait for a signal to this process, for ``MARK.go`` or for the longest hold, whichever comes first.

        In the main thread a handler that raises ends the wait with its exception; in another thread the
        main thread's handler has run when the wait ends.
        """
        SIGNALLED[0] = False
        with open(MARK + ".tmp", "w") as f:
            f.write(str(os.getpid()))
        os.replace(MARK + ".tmp", MARK)
        end = time.monotonic() + LONGEST_HOLD_S
        while not SIGNALLED[0]:
            if os.path.exists(MARK + ".go") or time.monotonic() > end:
                return
            time.sleep(0.01)   # a signal cuts it short; a handler that raises raises here

    def _paused(function):
        calls = [0]

        @functools.wraps(function)
        def paused(*args, **kwargs):
            if not ONLY or ONLY in " ".join(sys.argv) + repr(args) + repr(kwargs):
                calls[0] += 1
                if calls[0] == AT:
                    _hold()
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

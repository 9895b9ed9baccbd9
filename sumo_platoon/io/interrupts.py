"""SIGINT and SIGTERM during a command: one exception for both, or noted and held while outputs are written.

A run (or a comparison, a sweep) has two kinds of phases.  While it works
(netconvert, SUMO's insertion, the loop) a signal must stop it:
:func:`signals_raise` turns SIGINT and SIGTERM alike into :class:`Interrupted`.
While it writes what it has (the outputs, the summary, the move into place)
a signal must not cut a file in half: :class:`SignalNote` notes the signal,
and the run records that it was interrupted once everything is written.

Python runs signal handlers in the main thread only; in other threads both
are no-ops.
"""
from __future__ import annotations

import contextlib
import signal
import threading

#: The signals that stop a command.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT (Ctrl-C) or SIGTERM (``kill``, a cluster, a sweep cancelling) received; ``signum`` says which."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def reason(self) -> str:
        """``sigint`` or ``sigterm``: the ``reason`` of an interrupted run."""
        return signal.Signals(self.signum).name.lower()

    def describe(self) -> str:
        """The sentence a summary's ``cause`` starts with."""
        if self.signum == signal.SIGINT:
            return "interrupted by the user (Ctrl-C)"
        return f"terminated ({signal.Signals(self.signum).name})"


def as_interrupted(exc: BaseException) -> Interrupted:
    """A plain KeyboardInterrupt (Python's own SIGINT handler) as an :class:`Interrupted`."""
    return exc if isinstance(exc, Interrupted) else Interrupted(signal.SIGINT)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def handled_by(handler):
    """Within the block SIGINT and SIGTERM go to ``handler(signum, frame)`` (in the main thread; elsewhere
    nothing changes); the handlers before are back afterwards."""
    if not _main_thread():
        yield
        return
    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


@contextlib.contextmanager
def signals_raise(on_signal=None):
    """Within the block SIGINT and SIGTERM raise :class:`Interrupted` (``on_signal(signum)`` is called first)."""
    def handler(signum, frame):
        if on_signal is not None:
            on_signal(signum)
        raise Interrupted(signum)

    with handled_by(handler):
        yield


class SignalNote:
    """``with note:`` SIGINT and SIGTERM are noted, not raised; ``note.first`` is the first one (None: none).

    ``on_signal(signum)`` is called for each signal.  A note may be entered
    more than once; what it noted stays.
    """

    def __init__(self, on_signal=None):
        self.first: int | None = None
        self.count = 0
        self.on_signal = on_signal

    def _handler(self, signum, frame) -> None:
        if self.first is None:
            self.first = int(signum)
        self.count += 1
        if self.on_signal is not None:
            self.on_signal(signum)

    def __enter__(self) -> "SignalNote":
        self._handling = handled_by(self._handler)
        self._handling.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._handling.__exit__(*exc)

    @property
    def interrupted(self) -> Interrupted | None:
        """The first signal as an :class:`Interrupted` (None: none came)."""
        return None if self.first is None else Interrupted(self.first)


def file_size_limit_as_error() -> None:
    """Let a file-size limit (RLIMIT_FSIZE) fail the write with EFBIG instead of killing the process (SIGXFSZ)."""
    if hasattr(signal, "SIGXFSZ") and _main_thread():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

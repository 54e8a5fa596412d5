"""Signals that arrive while numba compiles or runs compiled code, and what a process must
do after one.

A Python exception raised by a signal handler inside a ctypes callback of llvmlite (numba's
compiler) is printed and lost, and one raised inside a Python function that compiled code
calls back (numba unpickles objects at run time) comes out of the compiled function as a
SystemError "returned a result with an exception set". So a handler that wants to raise asks
``resend_if_in_callback`` first: inside such a callback the signal is sent again 50 ms
later, and the handler returns.
Whoever restores the signal handlers afterwards calls ``cancel_resends`` first, so that a
resent signal cannot meet the default action (a silent kill). ``received`` tells whether any
signal came: the interpreter may then hold an "unhandled KeyboardInterrupt" flag and kill
itself at exit, so the command line exits directly.

``Deferred`` holds SIGINT/SIGTERM back while a consistent state is being written (the end
state of a run, its results): the block finishes, then its owner acts on ``caught``.
"""

from __future__ import annotations

import os
import signal
import threading
from typing import Any

_pending: list[threading.Timer] = []
_received = False


def note_signal() -> None:
    """Record that a signal was received (``received``)."""
    global _received
    _received = True


def received() -> bool:
    return _received


#: where an exception raised by a signal handler cannot propagate: llvmlite's callbacks
#: (compiling) and the Python that compiled code calls back into (running)
_CALLBACK_FILES = ("llvmlite", os.path.join("numba", "core", "serialize.py"))


def resend_if_in_callback(signum: int, frame: object) -> bool:
    """True (and ``signum`` resent to this process in 50 ms) when ``frame`` is inside a
    callback of llvmlite or of numba-compiled code (``_CALLBACK_FILES``)."""
    note_signal()
    f = frame
    while f is not None:
        name = getattr(getattr(f, "f_code", None), "co_filename", "")
        if any(part in name for part in _CALLBACK_FILES):
            timer = threading.Timer(0.05, os.kill, (os.getpid(), signum))
            timer.daemon = True
            _pending.append(timer)
            timer.start()
            return True
        f = getattr(f, "f_back", None)
    return False


def cancel_resends() -> None:
    """Cancel the resent signals not yet delivered (before the handlers are restored)."""
    while _pending:
        _pending.pop().cancel()


class Deferred:
    """SIGINT/SIGTERM are recorded in ``caught`` until the block is done (main thread only;
    elsewhere signals are not delivered to Python anyway)."""

    def __init__(self) -> None:
        self.caught: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> Deferred:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous = signal.getsignal(sig)
                if previous is not signal.SIG_IGN:  # an ignored SIGINT (background) stays so
                    self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: object) -> None:
        note_signal()
        self.caught = signum

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)

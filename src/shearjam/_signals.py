"""Signals that arrive while numba compiles, and what a process must do after one.

A Python exception raised by a signal handler inside a ctypes callback of llvmlite (numba's
compiler) is printed and lost, so a handler that wants to raise asks ``resend_if_compiling``
first: inside such a callback the signal is sent again 50 ms later, and the handler returns.
Whoever restores the signal handlers afterwards calls ``cancel_resends`` first, so that a
resent signal cannot meet the default action (a silent kill). ``received`` tells whether any
signal came: the interpreter may then hold an "unhandled KeyboardInterrupt" flag and kill
itself at exit, so the command line exits directly.
"""

from __future__ import annotations

import os
import threading

_pending: list[threading.Timer] = []
_received = False


def note_signal() -> None:
    """Record that a signal was received (``received``)."""
    global _received
    _received = True


def received() -> bool:
    return _received


def resend_if_compiling(signum: int, frame: object) -> bool:
    """True (and ``signum`` resent to this process in 50 ms) when ``frame`` is inside llvmlite."""
    note_signal()
    f = frame
    while f is not None:
        if "llvmlite" in getattr(getattr(f, "f_code", None), "co_filename", ""):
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

"""Signals that arrive while numba compiles.

A Python exception raised by a signal handler inside a ctypes callback of llvmlite (numba's
compiler) is printed and lost, so a handler that wants to raise asks ``resend_if_compiling``
first: inside such a callback the signal is sent again 50 ms later, and the handler returns.
"""

from __future__ import annotations

import os
import threading


def resend_if_compiling(signum: int, frame: object) -> bool:
    """True (and ``signum`` resent to this process in 50 ms) when ``frame`` is inside llvmlite."""
    f = frame
    while f is not None:
        if "llvmlite" in getattr(getattr(f, "f_code", None), "co_filename", ""):
            timer = threading.Timer(0.05, os.kill, (os.getpid(), signum))
            timer.daemon = True
            timer.start()
            return True
        f = getattr(f, "f_back", None)
    return False

"""The multiprocessing context of every local pool (sweeps, jamming studies)."""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import sys

#: a -W option for the processes that multiprocessing starts: the resource tracker's notice
#: that it removed the semaphores of a pool whose parent was SIGKILLed. It removes them (nothing
#: is left behind), and the notice names nothing a user could act on.
QUIET_TRACKER = "ignore:resource_tracker:UserWarning"


def worker_context() -> multiprocessing.context.BaseContext:
    """forkserver where available (no inherited locks or threads), else spawn; the processes
    it starts, the resource tracker among them, take ``QUIET_TRACKER``."""
    # multiprocessing passes sys.warnoptions to the interpreters it starts
    # (util._args_from_interpreter_flags); this process's own filters are already set
    if QUIET_TRACKER not in sys.warnoptions:
        sys.warnoptions.append(QUIET_TRACKER)
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")

"""The ``shearjam`` command line: one sub-command per module in this package.

Everything heavy (numpy, numba, scipy, matplotlib, pandas) is imported inside the handlers,
so that ``shearjam --version`` and ``--help`` are instant and a Ctrl-C or SIGTERM at any
moment after start-up is handled here: no traceback reaches the user. Exit statuses are the
same for every command (each epilog lists its own): 0 done, 1 a failure the command reports
(failed points, damaged files found, an internal error), 2 bad input or an unusable file or
directory, 3 ``run`` interrupted (checkpoint kept), 130 any other command interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys
import threading

from shearjam import _signals
from shearjam._version import __version__

#: Sub-command modules; each defines ``register(subparsers)`` that sets ``func(args) -> int``.
COMMANDS = ("run", "ramp", "sweep", "jam", "analyze", "report", "plot", "exponents", "demo",
            "snapshot", "store", "crosscheck")

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_RUN_INTERRUPTED = 3
EXIT_INTERRUPTED = 130
#: set (to anything) to see the traceback of an internal error
DEBUG_ENV = "SHEARJAM_DEBUG"


#: a negative number or list of numbers, as an option's value ("-1e-3", "-0.5,1")
_NEGATIVE_VALUE = re.compile(r"-(inf|nan|(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)"
                             r"(,[-+]?(inf|nan|(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?))*", re.I)


def attach_negative_values(words: list[str]) -> list[str]:
    """``--rate -1e-3`` -> ``--rate=-1e-3``: argparse reads "-1e-3" as an option (it takes
    only plain forms like -1 and -1.5 for numbers) and answers with its usage; attached,
    the value reaches the check that names the parameter and its allowed range."""
    out: list[str] = []
    for word in words:
        if out and out[-1].startswith("--") and "=" not in out[-1] \
                and _NEGATIVE_VALUE.fullmatch(word):
            out[-1] = f"{out[-1]}={word}"
        else:
            out.append(word)
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shearjam",
        description="Sheared frictionless grains near jamming: simulate, sweep, analyse, plot.",
        epilog="exit status (every command; see each command's --help): 0 done, 1 a failure "
        "the command reports, 2 bad input or an unusable file, 3 'run' interrupted after "
        "keeping its checkpoint, 130 another command interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"shearjam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _interrupt(signum: int, frame: object) -> None:
    """SIGINT/SIGTERM -> KeyboardInterrupt, except inside a callback of llvmlite (numba
    compiling) or of compiled code, where the exception would be lost or become a
    SystemError: the signal comes again 50 ms later instead."""
    if _signals.resend_if_in_callback(signum, frame):
        return
    raise KeyboardInterrupt(f"signal {signum}")


def _ignore_signals() -> None:
    """While exiting after an interrupt, a second Ctrl-C or SIGTERM changes nothing."""
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)


def _quiet_stdout() -> None:
    """After a closed pipe (``| head``): send the rest of stdout nowhere, silently."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Parse and run one command; returns its exit status and never lets a traceback out."""
    rc = _main(argv, restore_signals=argv is not None)
    if argv is None and (rc in (EXIT_RUN_INTERRUPTED, EXIT_INTERRUPTED) or _signals.received()):
        # An interrupt that landed in C code evaluating Python (numba, llvmlite) leaves the
        # interpreter's "unhandled KeyboardInterrupt" flag set, and it would then kill itself
        # with SIGINT at exit (status -2) although the interrupt was handled: exit directly.
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(rc)
    return rc


def _main(argv: list[str] | None, restore_signals: bool) -> int:
    words = sys.argv[1:] if argv is None else argv
    first = next((w for w in words if not w.startswith("-")), None)
    command = f"shearjam {first}" if first in COMMANDS else "shearjam"
    old: dict[int, object] = {}
    try:
        if threading.current_thread() is threading.main_thread():
            # SIGTERM acts like Ctrl-C everywhere (the engine traps both while it runs); a
            # SIGINT ignored by the caller (a background job) stays ignored
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous = signal.getsignal(sig)
                if previous is not signal.SIG_IGN:
                    old[sig] = signal.signal(sig, _interrupt)
        parser = build_parser()
        args, extra = parser.parse_known_args(attach_negative_values(words))
        if extra:  # the command's usage, not the top level's (which lists no options)
            commands = next(a for a in parser._actions
                            if isinstance(a, argparse._SubParsersAction))
            target = commands.choices.get(getattr(args, "command", None), parser)
            target.error(f"unrecognized arguments: {' '.join(extra)}")
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        command = f"shearjam {args.command}"
        return _dispatch(args, command)
    except KeyboardInterrupt:
        _ignore_signals()
        print(f"\n{command}: interrupted", file=sys.stderr)
        return EXIT_RUN_INTERRUPTED if command == "shearjam run" else EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_OK
    finally:
        _signals.cancel_resends()
        if restore_signals:  # main() called from Python: leave them as they were
            for sig, handler in old.items():
                signal.signal(sig, handler)
        else:  # the command is done: a signal now must not kill the exiting process
            _ignore_signals()


def _dispatch(args: argparse.Namespace, command: str) -> int:
    import warnings

    from shearjam.errors import Interrupted, ShearjamError

    def show(message: Warning | str, category: type, filename: str, lineno: int,
             file: object = None, line: str | None = None) -> None:
        print(f"{command}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = show
            return int(args.func(args) or 0)
    except Interrupted as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return EXIT_RUN_INTERRUPTED if command == "shearjam run" else EXIT_INTERRUPTED
    except ShearjamError as exc:
        _error(command, str(exc))
        return EXIT_BAD_INPUT
    except MemoryError:
        _error(command, "out of memory; use a smaller system (n) or a machine with more memory")
        return EXIT_BAD_INPUT
    except OSError as exc:
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        _error(command, f"{exc.strerror or exc}{where}")
        return EXIT_BAD_INPUT
    except (KeyboardInterrupt, BrokenPipeError, SystemExit):
        raise
    except SystemError as exc:
        if isinstance(exc.__cause__, KeyboardInterrupt):  # a resend that came too late
            raise exc.__cause__ from None
        return _internal_error(command, exc)
    except Exception as exc:
        return _internal_error(command, exc)


def _internal_error(command: str, exc: Exception) -> int:
    """A bug: one line, the traceback on request."""
    if os.environ.get(DEBUG_ENV):
        import traceback

        traceback.print_exception(exc)
    _error(command, f"internal error: {type(exc).__name__}: {exc} (please report it; "
           f"set {DEBUG_ENV}=1 to see the traceback)")
    return EXIT_FAILED


def _error(command: str, message: str) -> None:
    text = " ".join(message.split()) if "\n" not in message.strip() else message.strip()
    print(f"{command}: error: {text}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())

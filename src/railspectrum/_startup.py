"""The first moments of the ``railspectrum`` program: an interrupt before the command runs.

Both entry points — the console script ``railspectrum`` (``railspectrum.cli:main``) and
``python -m railspectrum`` — execute ``railspectrum/__init__.py`` before anything else of
railspectrum's, and it calls :func:`guard` first. When this process *is* the program
(:func:`started_as_program`), :func:`guard` makes SIGINT, SIGTERM and SIGHUP end it at
once with the command line's one line, ``railspectrum: error: interrupted (SIGINT);
nothing was written``, and exit status 128 + the signal
(:meth:`railspectrum.errors.ExitStatus.interrupted`) — no ``KeyboardInterrupt`` traceback
from the middle of an import, SIGTERM not a silent death. Nothing has been written then,
so there is nothing to clean up. :func:`railspectrum.cli.main` then installs the command's
own handling (:mod:`railspectrum.cli.signals`), which unwinds the command.

A program that imports railspectrum as a library is left alone: its signals keep their
handlers.

Before this module runs, the interpreter itself starts (its ``site`` module, ``.pth``
files, the console script's ``import re``): an interrupt then is Python's own, out of
railspectrum's reach. This module imports nothing but modules every interpreter has loaded
before it (``os``, ``sys``, ``_signal``), so that it takes effect within a fraction of a
millisecond of railspectrum's first line.
"""

import os
import sys

try:  # CPython's built-in module, loaded at start-up (signal.py, above it, builds enums)
    import _signal  # type: ignore[import-not-found]
except ImportError:  # pragma: no cover - another interpreter
    import signal as _signal

__all__ = ["guard", "interrupted_line", "started_as_program"]

#: The name of the program and of its package.
PROGRAM = "railspectrum"
#: The signals that end the program with one line (those of them this system has).
_NAMES = {getattr(_signal, name): name for name in ("SIGINT", "SIGTERM", "SIGHUP")
          if hasattr(_signal, name)}
#: Names a console script of the program has (setuptools' and pip's launchers).
_SCRIPT_NAMES = (PROGRAM, f"{PROGRAM}.exe", f"{PROGRAM}-script.py", f"{PROGRAM}-script.pyw")


def interrupted_line(name: str, what: str = "nothing was written") -> str:
    """The line an interrupt ends the program with: ``railspectrum: error: interrupted
    (SIGINT); nothing was written`` (``name`` the signal's, ``what`` what it left)."""
    return f"{PROGRAM}: error: interrupted ({name}); {what}"


def started_as_program() -> bool:
    """Whether this process runs the ``railspectrum`` program (while its package is first
    imported): ``python -m railspectrum …``, or the console script ``railspectrum``."""
    argv = sys.argv
    if argv and argv[0] == "-m":  # python -m, while the module is found
        # The interpreter's own arguments end with "-m railspectrum" (or "-mrailspectrum");
        # the module's arguments follow.
        orig = list(getattr(sys, "orig_argv", ()))
        head = orig[:len(orig) - (len(argv) - 1)]
        return head[-1:] == [f"-m{PROGRAM}"] or head[-2:] == ["-m", PROGRAM]
    main = sys.modules.get("__main__")
    script = getattr(main, "__file__", None)
    return bool(argv) and script is not None and script == argv[0] and \
        os.path.basename(script) in _SCRIPT_NAMES


def _end(signum: int, frame: object) -> None:
    line = interrupted_line(_NAMES.get(signum, f"signal {signum}")) + "\n"
    try:
        os.write(2, line.encode("utf-8"))
    except OSError:  # standard error closed: nothing more to say
        pass
    os._exit(128 + signum)


def guard() -> bool:
    """Make SIGINT, SIGTERM and SIGHUP end the program at once, with its one line, if this
    process is the program (:func:`started_as_program`); ``True`` if so.

    Signals set to be ignored (``nohup``, a shell's background job) stay ignored.
    """
    if not started_as_program():
        return False
    for signum in _NAMES:
        try:
            if _signal.getsignal(signum) != _signal.SIG_IGN:
                _signal.signal(signum, _end)
        except (ValueError, OSError):  # not the main thread
            return False
    return True

"""Process state: the signals, what is held when, what a forked worker inherits.

Everything railspectrum keeps about its own process is here, in one object
(:data:`STATE`, a :class:`ProcessState`): a signal handler and an at-fork hook get no
arguments of their own, so what they read must be the process's. The stages, in the
order a command meets them (docs/architecture.md, "Process state", says the same):

* **The first moments** — ``railspectrum/__init__.py`` calls :func:`guard` before anything
  else of railspectrum's: when this process *is* the program (:func:`started_as_program`:
  ``python -m railspectrum``, the console script), SIGINT, SIGTERM and SIGHUP end it at
  once with its one line, ``railspectrum: error: interrupted (SIGINT); nothing was
  written``, and exit status 128 + the signal
  (:meth:`railspectrum.errors.ExitStatus.interrupted`). Nothing has been written then. A
  program that imports railspectrum as a library keeps its handlers. So that the guard
  takes effect within a fraction of a millisecond, this module imports only what every
  interpreter has loaded before it (``os``, ``sys``, ``_signal``); the rest of the
  standard library it uses is imported where it is used.
* **The command** — :func:`install` (the first thing :func:`railspectrum.cli.main` does)
  makes each of them raise :class:`Interrupted` in the main process, so that the command
  unwinds (staging removed, the output folder untouched, the lock released) and ends with
  one line (:func:`interrupted_line`). A second signal while it unwinds gets the default
  action. :func:`disarm` ends it: a signal then changes nothing, and :func:`finish` (the
  program) or :func:`restore` (a caller in Python) follows.
* **Held** — :func:`signals_held` holds SIGINT, SIGTERM, SIGHUP and SIGALRM until its block
  is done (the swap of an output folder, the start of a thread or a worker process); the
  handler of a signal received meanwhile runs just after the block.
* **A lost interrupt** — an exception raised by a signal handler is lost where Python
  cannot raise one (a weak-reference callback, ``__del__``): a :data:`sys.unraisablehook`
  raises it again a moment later (SIGALRM, 1 ms). One can also be lost without a trace (C
  code that clears an exception, a library that catches every one): the signal was
  received all the same, so a folder is never swapped in after one
  (:func:`raise_if_lost`, called by :meth:`railspectrum.io.files.StagedOutput.commit`), and
  a command that ends after one ends with its line and status (:func:`lost`). Once a
  signal has been received, the other exceptions Python cannot raise are not reported:
  they are the finalizers of objects whose construction the interrupt cut short.
* **What the command wrote** — the folders it replaced (:func:`committed_outputs`) and the
  previous outputs it could not remove (:func:`left_behind`), for its last line.
* **A forked worker** — a child forked from this process (the figure workers, the lift
  charts' child) inherits the state as it was; :meth:`ProcessState.forked` (an at-fork
  hook) gives it the handlers of before a :func:`signals_held` block, forgets the block,
  and closes the folder locks (a worker must not keep a folder locked after its parent
  has gone). The command's handler, in a child, ends it at once and quietly (the parent
  cleans up); :func:`start_worker`, a worker's first step, leaves SIGINT to the parent
  and has the worker die with it.
"""

import os
import sys

TYPE_CHECKING = False
if TYPE_CHECKING:  # the types of the stubs; at run time the built-in module (see above)
    import signal as _signal
    from collections.abc import Callable
    from pathlib import Path
    from types import FrameType
    from typing import Any

    Handler = Callable[[int, FrameType | None], Any] | int | _signal.Handlers | None
else:
    try:  # CPython's built-in module, loaded at start-up (signal.py, above it, builds enums)
        import _signal
    except ImportError:  # pragma: no cover - another interpreter
        import signal as _signal

__all__ = [
    "HANDLED",
    "HELD_SIGNALS",
    "PROGRAM",
    "STATE",
    "Interrupted",
    "ProcessState",
    "committed_outputs",
    "disarm",
    "finish",
    "forget_committed",
    "guard",
    "install",
    "interrupted_line",
    "leave_signals_to_main_thread",
    "leave_signals_to_parent",
    "left_behind",
    "left_behind_line",
    "lost",
    "raise_if_lost",
    "restore",
    "signals_held",
    "start_worker",
    "started_as_program",
]

#: The name of the program and of its package.
PROGRAM = "railspectrum"
#: The names of the signals this module handles (those of them this system has).
_NAMES: dict[int, str] = {getattr(_signal, name): name
                          for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGALRM")
                          if hasattr(_signal, name)}
#: The signals that end a command with one line (those of them this system has).
HANDLED: tuple[int, ...] = tuple(s for s, name in _NAMES.items() if name != "SIGALRM")
#: Signals held by :func:`signals_held`: those that end a command, and SIGALRM, by which a
#: lost interrupt is raised again.
HELD_SIGNALS: frozenset[int] = frozenset(_NAMES)
#: Names a console script of the program has (setuptools' and pip's launchers).
_SCRIPT_NAMES = (PROGRAM, f"{PROGRAM}.exe", f"{PROGRAM}-script.py", f"{PROGRAM}-script.pyw")
#: How soon a lost interrupt is raised again, s.
_RETRY_SECONDS = 0.001
#: ``PR_SET_PDEATHSIG`` of Linux ``prctl(2)``.
_PR_SET_PDEATHSIG = 1


class ProcessState:
    """What this process holds of its signals and of its outputs (the one instance:
    :data:`STATE`).

    Attributes
    ----------
    main_pid
        The process whose command :func:`install` armed (``None``: none); in a forked
        child it is the parent's, which is how the handler knows it runs in a child.
    armed
        Whether a signal raises :class:`Interrupted` (from :func:`install` to
        :func:`disarm`).
    received
        The first signal the command received (``None``: none yet).
    reported
        Whether its interrupt has been said (:func:`interrupted_line`).
    previous_hook, previous_alarm
        The :data:`sys.unraisablehook` and the SIGALRM handler that :func:`install` and a
        lost interrupt replaced (``None``: not replaced).
    held_depth
        How many :func:`signals_held` blocks of the main thread are open.
    held_handlers
        The Python handlers the outermost of them replaced (signal → handler), while it
        runs.
    held_received
        The signals received while held, in order, delivered at the end of the block.
    committed
        The output folders this command replaced (:func:`committed_outputs`).
    left_behind
        ``(output folder, staging folder)`` of each previous output that could not be
        removed after its folder was replaced (:func:`left_behind`).
    lock_fds
        The file descriptors of the folder locks this process holds
        (:func:`railspectrum.io.files.folder_lock`).
    """

    __slots__ = ("armed", "committed", "held_depth", "held_handlers", "held_received",
                 "left_behind", "lock_fds", "main_pid", "previous_alarm", "previous_hook",
                 "received", "reported")

    def __init__(self) -> None:
        self.main_pid: int | None = None
        self.armed = False
        self.received: int | None = None
        self.reported = False
        self.previous_hook: Any = None
        self.previous_alarm: Handler = None
        self.held_depth = 0
        self.held_handlers: dict[int, Handler] = {}
        self.held_received: list[int] = []
        self.committed: list[Path] = []
        self.left_behind: list[tuple[Path, Path]] = []
        self.lock_fds: set[int] = set()

    def in_main_process(self) -> bool:
        """Whether this is the process whose command :func:`install` armed."""
        return os.getpid() == self.main_pid

    def forked(self) -> None:
        """In a child just forked (an at-fork hook): the handlers of before a
        :func:`signals_held` block that was open, no block, and no folder lock."""
        for s, handler in self.held_handlers.items():
            try:
                _signal.signal(s, handler)
            except (ValueError, OSError, TypeError):
                pass
        self.held_handlers.clear()
        self.held_received.clear()
        self.held_depth = 0
        for fd in list(self.lock_fds):
            try:
                os.close(fd)
            except OSError:
                pass
        self.lock_fds.clear()


#: The state of this process. Module-level because it is the process's: a signal handler
#: and an at-fork hook are called with no state of their own, and a child forked from the
#: process inherits it as it is.
STATE = ProcessState()

if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=STATE.forked)


def _name(signum: int) -> str:
    name = _NAMES.get(signum)
    if name is None:
        import signal

        try:
            name = signal.Signals(signum).name
        except ValueError:
            name = f"signal {signum}"
    return name


def _exit_status(signum: int) -> int:
    # railspectrum.errors.ExitStatus.interrupted (not imported here: see the module's text).
    return 128 + int(signum)


def _line(name: str, what: str = "nothing was written") -> str:
    """``railspectrum: error: interrupted (SIGINT); nothing was written``."""
    return f"{PROGRAM}: error: interrupted ({name}); {what}"


# --------------------------------------------------------------------------------------
# The first moments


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
    line = _line(_name(signum)) + "\n"
    try:
        os.write(2, line.encode("utf-8"))
    except OSError:  # standard error closed: nothing more to say
        pass
    os._exit(_exit_status(signum))


def guard() -> bool:
    """Make SIGINT, SIGTERM and SIGHUP end the program at once, with its one line, if this
    process is the program (:func:`started_as_program`); ``True`` if so.

    Signals set to be ignored (``nohup``, a shell's background job) stay ignored.
    """
    if not started_as_program():
        return False
    for signum in HANDLED:
        try:
            if _signal.getsignal(signum) != _signal.SIG_IGN:
                _signal.signal(signum, _end)
        except (ValueError, OSError):  # not the main thread
            return False
    return True


# --------------------------------------------------------------------------------------
# The command


class Interrupted(BaseException):
    """The command was interrupted by signal ``signum`` (not an :class:`Exception`, so that
    nothing but the command line catches it; not a :class:`KeyboardInterrupt`, so that
    click does not turn it into its own abort)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        """The signal's name: ``SIGTERM``."""
        return _name(self.signum)


def interrupted_line(exc: BaseException) -> tuple[int, str]:
    """The exit status and the line of an interrupt (:class:`Interrupted` or a
    :class:`KeyboardInterrupt`): what it left written, if anything. The interrupt counts as
    reported (:func:`lost`)."""
    STATE.reported = True
    signum = exc.signum if isinstance(exc, Interrupted) else int(_signal.SIGINT)
    done = committed_outputs()
    if done:
        left = "".join(f"; {left_behind_line(out, root)}" for out, root in left_behind())
        return _exit_status(signum), _line(
            _name(signum), f"after writing {', '.join(str(p) for p in done)} in full{left}")
    return _exit_status(signum), _line(_name(signum))


def _handler(signum: int, frame: "FrameType | None") -> None:
    if not STATE.in_main_process():
        # A forked worker: end now, quietly; the parent cleans up.
        os._exit(_exit_status(signum))
    if not STATE.armed:
        return  # the command has ended (and is saying how): nothing left to interrupt
    STATE.received = signum
    for s in HANDLED:  # a second signal while unwinding: the default action
        try:
            _signal.signal(s, _signal.SIG_DFL)
        except (ValueError, OSError):
            pass
    raise Interrupted(signum)


def _again(signum: int, frame: "FrameType | None") -> None:
    """SIGALRM: raise the interrupt that was lost, now."""
    if STATE.armed and STATE.received is not None and STATE.in_main_process():
        raise Interrupted(STATE.received)


def _unraisable(unraisable: "Any") -> None:
    """An :class:`Interrupted` Python could not raise: raise it again in a moment. Once a
    signal has been received, any other exception Python cannot raise is not reported:
    it is the interrupt's debris (the finalizer of an object whose construction the
    interrupt cut short: pyparsing's ``Forward.__del__`` on a grammar half built, seen
    when Ctrl-C came while Fig. 8 built its mathtext parser)."""
    if isinstance(unraisable.exc_value, Interrupted) and hasattr(_signal, "setitimer"):
        try:
            previous = _signal.signal(_signal.SIGALRM, _again)
            if STATE.previous_alarm is None:
                STATE.previous_alarm = previous
        except (ValueError, OSError):
            pass
        _signal.setitimer(_signal.ITIMER_REAL, _RETRY_SECONDS)
        return
    if STATE.received is not None and STATE.in_main_process():
        return
    (STATE.previous_hook or sys.__unraisablehook__)(unraisable)


def raise_if_lost() -> None:
    """Raise :class:`Interrupted` if a signal was received (armed, in this process) whose
    interrupt has not been reported: it was lost on its way (module docstring).

    The check before a folder is swapped in
    (:meth:`railspectrum.io.files.StagedOutput.commit`, with the signals held): where the
    interrupt went its way, the commit is never reached; where it was lost, the commit is
    refused here and the run unwinds as from the signal itself. Outside a command (not
    armed) it does nothing.
    """
    interrupt = lost() if STATE.armed else None
    if interrupt is not None:
        raise interrupt


def lost() -> Interrupted | None:
    """The interrupt of a signal received and never reported (lost on its way), if any.

    For the command line as a command ends normally: it then ends as interrupted, with the
    line of :func:`interrupted_line` (what was written, in full, before it).
    """
    if STATE.received is not None and not STATE.reported and STATE.in_main_process():
        return Interrupted(STATE.received)
    return None


def install() -> "dict[int, Handler]":
    """Make SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in this process; one
    that is ignored (``nohup``) stays ignored. The command starts afresh: nothing received,
    nothing replaced (:func:`forget_committed`).

    Returns
    -------
    dict
        The handlers they had (for :func:`restore`); empty where handlers cannot be set
        (not the main thread).
    """
    STATE.main_pid = os.getpid()
    STATE.received = None
    STATE.reported = False
    STATE.armed = True
    STATE.previous_alarm = None
    forget_committed()
    previous: dict[int, Handler] = {}
    for s in HANDLED:
        # A signal the caller ignores stays ignored (``nohup railspectrum run``: a hangup
        # must not end the run).
        if _signal.getsignal(s) == _signal.SIG_IGN:
            continue
        try:
            previous[s] = _signal.signal(s, _handler)
        except (ValueError, OSError):  # not the main thread
            break
    if previous and sys.unraisablehook is not _unraisable:
        STATE.previous_hook = sys.unraisablehook
        sys.unraisablehook = _unraisable
    return previous


def disarm() -> None:
    """From now on a signal no longer raises :class:`Interrupted` (the command has ended).

    Called as the command's last step; a signal before it is still raised there, and one
    after it changes nothing.
    """
    STATE.armed = False


def restore(previous: "dict[int, Handler]") -> None:
    """Give the signals the handlers :func:`install` returned (and SIGALRM and
    :data:`sys.unraisablehook` theirs)."""
    for s, handler in previous.items():
        try:
            _signal.signal(s, handler if handler is not None else _signal.SIG_DFL)
        except (ValueError, OSError, TypeError):
            pass
    if STATE.previous_alarm is not None:
        try:
            _signal.setitimer(_signal.ITIMER_REAL, 0)
            _signal.signal(_signal.SIGALRM, STATE.previous_alarm)
        except (ValueError, OSError, TypeError):
            pass
        STATE.previous_alarm = None
    if sys.unraisablehook is _unraisable:
        sys.unraisablehook = STATE.previous_hook or sys.__unraisablehook__
        STATE.previous_hook = None


def finish() -> None:
    """After the command, in a program that is about to exit: the signals are ignored.

    The command has ended and said so; a signal now changes nothing: the process ends with
    the command's exit status. (Python, as it finalizes, gives handled signals their
    default action back — which would end the process by the signal — but keeps an
    ignored signal ignored.) Standard output and error are flushed first.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    if hasattr(_signal, "setitimer"):
        _signal.setitimer(_signal.ITIMER_REAL, 0)
    for s in HELD_SIGNALS:
        try:
            _signal.signal(s, _signal.SIG_IGN)
        except (ValueError, OSError):
            pass


# --------------------------------------------------------------------------------------
# Held


def _hold_for_later(signum: int, frame: object) -> None:
    """The Python handler of a held signal: note it, for the end of the block; or, where
    no block holds it any more (it ended while putting the handlers back), put the signal's
    own handler back and deliver it to that one."""
    if STATE.held_depth > 0:
        if signum not in STATE.held_received:
            STATE.held_received.append(signum)
        return
    handler = STATE.held_handlers.pop(signum, None)
    if handler is not None:
        _signal.signal(signum, handler)
        _signal.raise_signal(signum)


class signals_held:  # used as a function is: ``with signals_held():``
    """Hold :data:`HELD_SIGNALS` (SIGINT, SIGTERM, SIGHUP, SIGALRM) until the block is done;
    then they are delivered.

    For what an interrupt must not cut in two: the swap of a run's folder, and the start
    of a thread or a worker process (an interrupt raised while ``Thread.start`` waits for
    the thread leaves one its pool does not know). A process forked inside the block
    starts with them blocked, and must unblock them itself (:func:`start_worker`); its
    Python handlers are those from before the block (:meth:`ProcessState.forked`).

    Two things hold them. This thread blocks them (``pthread_sigmask``), so that none
    interrupts it. But the system gives a signal sent to the process to any thread that
    does not block it (numpy's BLAS, Arrow's thread pool and jemalloc start threads that
    block none), and Python then runs its handler in the main thread, blocked or not: so
    in the main thread the outermost block also replaces each handler that is a Python
    function by one that notes the signal, and at its end puts the handlers back and
    raises the noted signals again (``signal.raise_signal``), whose handlers then run as
    just after the block. A handler that is not a Python function (``SIG_DFL``,
    ``SIG_IGN``) is left as it is: the default action still ends the process at once.

    (A class rather than a generator: :mod:`contextlib` is not among what this module may
    import. An interrupt raised while the block is entered ends it as one raised in it.)
    """

    __slots__ = ("_before", "_main", "_outermost")

    def __enter__(self) -> None:
        if not hasattr(_signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
            self._before = None
            return
        import threading

        self._main = threading.current_thread() is threading.main_thread()
        self._outermost = self._main and STATE.held_depth == 0
        # The mask as it is (nothing added): the end restores it, whichever step below an
        # interrupt raised before the handlers are replaced cuts short.
        self._before = _signal.pthread_sigmask(_signal.SIG_BLOCK, ())
        STATE.held_depth += self._main
        try:
            _signal.pthread_sigmask(_signal.SIG_BLOCK, HELD_SIGNALS)
            if self._outermost:
                for s in HELD_SIGNALS:
                    handler = _signal.getsignal(s)
                    if callable(handler) and handler is not _hold_for_later:
                        STATE.held_handlers[s] = _signal.signal(s, _hold_for_later)
        except BaseException:
            self._release()
            raise

    def __exit__(self, *exc: object) -> None:
        if self._before is not None:
            self._release()

    def _release(self) -> None:
        STATE.held_depth -= self._main
        _signal.pthread_sigmask(_signal.SIG_SETMASK, self._before or ())  # one pending: now
        if self._outermost:
            received = list(STATE.held_received)
            STATE.held_received.clear()
            for s in list(STATE.held_handlers):
                handler = STATE.held_handlers.get(s)
                # (Not if set anew in the block, or put back by _hold_for_later already.)
                if handler is not None and _signal.getsignal(s) is _hold_for_later:
                    _signal.signal(s, handler)
                STATE.held_handlers.pop(s, None)  # only once put back: see _hold_for_later
            for s in received:
                _signal.raise_signal(s)


def leave_signals_to_main_thread() -> None:
    """In a helper thread, as its first step: SIGINT, SIGTERM, SIGHUP and SIGALRM are never
    delivered to it, always to the main thread, whose handlers raise the interrupt there
    and whose :func:`signals_held` then holds them (the commit's swap is never cut in
    two by a signal a helper thread received)."""
    if hasattr(_signal, "pthread_sigmask"):
        _signal.pthread_sigmask(_signal.SIG_BLOCK, HELD_SIGNALS)


# --------------------------------------------------------------------------------------
# What the command wrote


def committed_outputs() -> "tuple[Path, ...]":
    """The output folders this process has replaced since :func:`forget_committed`."""
    return tuple(STATE.committed)


def left_behind() -> "tuple[tuple[Path, Path], ...]":
    """The previous outputs that could not be removed after their folder was replaced
    (since :func:`forget_committed`): ``(output folder, staging folder left beside it)``."""
    return tuple(STATE.left_behind)


def left_behind_line(out_dir: "Path", root: "Path") -> str:
    """What the command line says of a previous output it could not remove."""
    return (f"{out_dir}: the previous output could not all be removed; what is left of it is "
            f"in {root} (the next run into {out_dir} removes it, or remove it yourself)")


def forget_committed() -> None:
    """Forget the folders replaced so far (:func:`install` does this as a command starts)."""
    STATE.committed.clear()
    STATE.left_behind.clear()


# --------------------------------------------------------------------------------------
# A worker


def leave_signals_to_parent(*names: str) -> None:
    """Ignore the signals named (those of them this system has): a worker whose parent
    handles them, and stops it (a study's Dask workers, SIGINT and SIGHUP, which a terminal
    sends to the whole process group)."""
    for name in names:
        s = getattr(_signal, name, None)
        if s is not None:
            try:
                _signal.signal(s, _signal.SIG_IGN)
            except (ValueError, OSError):
                pass


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel kill this process (SIGKILL) when its parent dies (Linux only).

    ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: a worker whose parent was killed outright
    (SIGKILL, the OOM killer) ends at once and silently, instead of drawing on and then
    printing a ``BrokenPipeError`` traceback on a pipe nobody reads. If the parent died
    before this ran, the worker leaves at once. Elsewhere nothing is done.
    """
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        failed = libc.prctl(_PR_SET_PDEATHSIG, int(_signal.SIGKILL), 0, 0, 0) != 0
    except (OSError, AttributeError):
        return
    if not failed and os.getppid() != parent_pid:
        os._exit(0)


def start_worker(parent_pid: int | None = None) -> None:
    """A worker process's first step (the figure workers, the lift charts' child): SIGINT
    is the parent's to handle, the signals held while it was started are unblocked, and
    the worker dies with its parent.

    On Ctrl-C the terminal signals the whole process group; the parent stops the pool and
    lets the workers finish their figure and leave, so a worker ignores the signal (rather
    than dying with a traceback on a pipe the parent still reads). With ``parent_pid`` (a
    pool started from the parent's main thread: the death signal follows the thread that
    started the worker) it is killed when the parent dies (:func:`_die_with_parent`).
    """
    leave_signals_to_parent("SIGINT")
    if hasattr(_signal, "pthread_sigmask"):  # held while it started (signals_held)
        _signal.pthread_sigmask(_signal.SIG_UNBLOCK, HELD_SIGNALS)
    if parent_pid is not None:
        _die_with_parent(parent_pid)

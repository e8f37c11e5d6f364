"""Ctrl-C, SIGTERM and SIGHUP for every command: the one place that handles them.

:func:`~firmware_tools.cli.main` goes through four phases (:func:`start`, :func:`running`,
:func:`settled`, :func:`finish`); ``run`` and ``servos`` put their own handlers on top for
a while (:func:`handling`); a command that writes what it kept holds them off while it
writes (:func:`holding`).

- **Start-up** (the command's module imported, its options read): a signal is only
  counted, and the command does not start: exit 130, one line, no traceback (a
  KeyboardInterrupt inside an import would leave a half-imported module and print its
  traceback). A second signal exits at once.
- **Running**: the first SIGINT, SIGTERM or SIGHUP raises KeyboardInterrupt in the main
  thread (the command stops cleanly: its pool or cluster shut down, what it keeps written,
  exit 130); any further one exits at once (:func:`exit_now`: child processes killed, exit
  130, no traceback, no wait on anything).
- **Settled** (the command returned its code): a signal exits at once with that code;
  at the very end of a program (``firmware-tools``, ``python -m firmware_tools``) Ctrl-C
  and SIGHUP are ignored, so that the interpreter's own shutdown, which puts the default
  handlers back, can never turn a finished command into a death by SIGINT.

This module imports nothing heavy: ``main`` imports it before the command's module.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any, NoReturn

EXIT_INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for a command stopped by Ctrl-C

#: What stops a command: Ctrl-C, kill / systemd (SIGTERM), the terminal closed (SIGHUP).
STOP_SIGNALS: tuple[str, ...] = ("SIGINT", "SIGTERM", "SIGHUP")


class _State:
    """The process's signal state (module-level: one per process)."""

    def __init__(self) -> None:
        self.count = 0  # stop signals received since start()
        self.first: str | None = None  # the name of the first
        self.phase = "off"  # off, startup, running, settled
        self.code = EXIT_INTERRUPTED  # the exit code of an exit at once
        self.hold = 0  # depth of holding(): signals counted, acted on at its end
        self.held: list[str] = []


_state = _State()


def _signals(names: tuple[str, ...]) -> list[signal.Signals]:
    return [s for n in names if (s := getattr(signal, n, None)) is not None]


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def received() -> int:
    """How many stop signals this process received since :func:`start`."""
    return _state.count


def first_signal() -> str | None:
    """The name of the first stop signal received (``SIGINT`` ...), or None."""
    return _state.first


def say(line: str) -> None:
    """One line on stderr, which may be a closed pipe."""
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def kill_children(timeout: float = 1.0) -> None:
    """Kill this process's multiprocessing children (a pool's workers, a local cluster's
    worker processes) and reap them; never raises."""
    mp = sys.modules.get("multiprocessing")
    if mp is None:
        return
    try:
        children = list(mp.active_children())
    except Exception:  # noqa: BLE001 - on the way out: nothing may stop the exit
        return
    for p in children:
        with contextlib.suppress(Exception):
            p.kill()
    for p in children:
        with contextlib.suppress(Exception):
            p.join(timeout / max(1, len(children)))


def exit_now(code: int = EXIT_INTERRUPTED) -> NoReturn:
    """Exit at once with ``code``: children killed, stdout and stderr flushed, no
    clean-up, no atexit (nothing to wait on, so nothing can hang)."""
    kill_children()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


_THREAD_HOOK = threading.excepthook


def _quiet_thread_exit(args: threading.ExceptHookArgs) -> None:
    """After a stop signal, a helper thread that dies of the shut-down it causes (a
    process pool's manager finding its workers gone) says nothing: the command says what
    happened in its one line (tests/test_signals.py: no traceback at any moment)."""


def _on_signal(signum: int, frame: object) -> None:
    """The handler of the stop signals in every phase of :func:`main`."""
    st = _state
    name = signal.Signals(signum).name
    threading.excepthook = _quiet_thread_exit  # the shut-down's threads: quiet
    # ... and the event loop's too: a Dask client's gather cancelled by the stop ends its
    # tasks with AllExit, which asyncio logs as "Task exception was never retrieved"
    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    st.count += 1
    st.first = st.first or name
    if st.hold:
        st.held.append(name)
        return
    if st.count == 1:
        if st.phase == "running":
            raise KeyboardInterrupt(name)
        if st.phase == "startup":
            return  # main says so once the command's module is imported
    _act(name)


def _act(name: str) -> None:
    """A signal after the first (or any once settled): exit at once, with the command's
    code once it has one."""
    if _state.phase in ("startup", "running"):
        say(f"firmware-tools: interrupted again ({name}): stopping now")
        exit_now(EXIT_INTERRUPTED)
    if _state.phase == "settled":
        exit_now(_state.code)


def _install(handler: Any, names: tuple[str, ...] = STOP_SIGNALS) -> dict[signal.Signals, Any]:
    old: dict[signal.Signals, Any] = {}
    for sig in _signals(names):
        old[sig] = signal.signal(sig, handler)
    return old


def _restore(old: dict[signal.Signals, Any]) -> None:
    for sig, handler in old.items():
        with contextlib.suppress(ValueError, TypeError, OSError):
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


def start() -> dict[signal.Signals, Any] | None:
    """Start-up: from here a stop signal is counted (and a second exits at once); returns
    the handlers to put back (None off the main thread, where nothing is installed)."""
    if not _in_main_thread():
        return None
    _state.__init__()
    _state.phase = "startup"
    return _install(_on_signal)


def running() -> None:
    """The command runs: the first stop signal raises KeyboardInterrupt."""
    _state.phase = "running" if _state.phase != "off" else "off"


def settled(code: int) -> None:
    """The command has its exit code: a stop signal now exits at once with it."""
    if _state.phase != "off":
        _state.phase, _state.code = "settled", code


def finish(old: dict[signal.Signals, Any] | None, program: bool) -> None:
    """The end of :func:`main`: the handlers put back, or, for the program, Ctrl-C and
    SIGHUP ignored until the process is gone (SIGTERM keeps exiting at once)."""
    if old is None:
        return
    if program:
        for sig in _signals(("SIGINT", "SIGHUP")):
            signal.signal(sig, signal.SIG_IGN)
        return
    _state.phase = "off"
    _restore(old)
    threading.excepthook = _THREAD_HOOK  # an in-process caller gets its own back


@contextlib.contextmanager
def holding() -> Iterator[None]:
    """Signals are counted but not acted on inside (a file being written); at the end, a
    first one raises KeyboardInterrupt, a later one exits at once, as they would have."""
    if not _in_main_thread() or _state.phase == "off":
        yield
        return
    _state.hold += 1
    try:
        yield
    finally:
        _state.hold -= 1
        if not _state.hold and _state.held:
            held, _state.held = _state.held, []
            if _state.phase == "running" and _state.count == 1:  # the first, inside
                raise KeyboardInterrupt(held[0])
            _act(held[-1])


@contextlib.contextmanager
def handling(on_signal: Callable[[str, int], None],
             names: tuple[str, ...] = (*STOP_SIGNALS, "SIGQUIT")) -> Iterator[None]:
    """Inside, each of ``names`` calls ``on_signal(name, n)`` (``n``: how many of that
    signal so far, inside) instead of anything else; nothing is raised unless
    ``on_signal`` raises. ``run`` and ``servos`` stop their loops this way. The handlers
    in place before are put back at the end (off the main thread: nothing is changed)."""
    if not _in_main_thread():
        yield
        return
    counts: dict[str, int] = {}

    def handler(signum: int, frame: object) -> None:
        name = signal.Signals(signum).name
        counts[name] = counts.get(name, 0) + 1
        on_signal(name, counts[name])

    old = _install(handler, names)
    try:
        yield
    finally:
        _restore(old)

"""Ctrl-C that is never lost: a SIGINT handler that re-raises until the command has stopped.

Python turns SIGINT into :class:`KeyboardInterrupt` in the main thread, but two libraries the CLI runs
swallow it when it arrives inside them:

- CasADi's IPOPT interface polls Python for signals, catches the interrupt, prints
  ``WARNING("KeyboardInterruptException")`` and returns a failed solve, after which the caller carries on;
- llvmlite calls back into Python while numba compiles or loads code (``_raw_object_cache_notify``), and an
  exception raised in a ctypes callback is printed as "Exception ignored" with a traceback, and dropped.

Measured before this module on ``bsrvh roa --grid 61 --samples 5000``: an interrupt sent 4 s or 12 s after the
start was swallowed and the run went on for 19-25 s and exited 0. The guard below records the interrupt and
re-delivers it every :data:`REPEAT_S` seconds (with :func:`_thread.interrupt_main`) until
:func:`stop` is called by the CLI's ``except KeyboardInterrupt`` clause, so the next Python bytecode outside the
swallowing callback raises it. Code that calls IPOPT wraps the call in :func:`deferred`: the interrupt is held
during the solve (short, bounded by ``max_iter``) and raised after it, so CasADi prints no warning lines and the
user sees one line. Under the guard, :data:`sys.unraisablehook` drops an ignored ``KeyboardInterrupt`` silently
(it is re-delivered) and passes every other unraisable exception to the previous hook.

The guard is installed by the CLI only (:func:`analysis.cli.main`); library and notebook use keep Python's
handler, and :func:`deferred` is then a no-op.

Examples
--------
>>> with guard():
...     pass
>>> interrupted()
False
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import sys
import threading
from typing import Iterator

__all__ = ["deferred", "forget_unhandled", "guard", "interrupted", "stop"]

#: Seconds between re-deliveries of a swallowed interrupt.
REPEAT_S = 0.25
#: Re-deliveries before the guard gives up (a command that ignores this many keeps running), 60 s in all.
MAX_REPEATS = 240

_state = {"pending": False, "stopped": False, "deferred": 0}
_wake = threading.Event()
#: Held while the re-delivery thread checks ``stopped`` and calls ``interrupt_main``, and by :func:`stop`: once
#: :func:`stop` has returned no re-delivery can start, so none reaches Python's own handler after :func:`guard`
#: has restored it (that race killed the process with SIGINT, exit -2, after the one line was printed).
_lock = threading.Lock()
_threads: list[threading.Thread] = []


def interrupted() -> bool:
    """True once SIGINT has arrived under :func:`guard`."""
    return _state["pending"]


def stop() -> None:
    """The interrupt has been handled: deliver no more (call first in the ``except KeyboardInterrupt`` clause)."""
    with _lock:
        _state["stopped"] = True
        _wake.set()


def forget_unhandled() -> bool:
    """Clear CPython's record of an unhandled KeyboardInterrupt once the CLI has handled it; True if one was set.

    CPython sets a process-wide flag whenever a KeyboardInterrupt leaves code run through ``PyRun_String`` (which
    extension modules call while they are imported), and at exit it then kills itself with SIGINT instead of
    returning the exit status, even though the interrupt was caught and handled further up. Measured on
    ``bsrvh roa`` interrupted 1.5 s in, during the imports: "bsrvh: interrupted" and then death by SIGINT (status
    -2 instead of 130) in about 1 run in 15, ``strace`` showing ``kill(self, SIGINT)`` after finalisation. The
    flag is the C global ``_Py_UnhandledKeyboardInterrupt`` up to Python 3.11; where it is not found (3.12 moved
    it into the runtime state) this does nothing.

    Examples
    --------
    >>> forget_unhandled()
    False
    """
    import ctypes

    try:
        flag = ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt")
    except (AttributeError, ValueError):  # not exported by this interpreter
        return False
    was_set = bool(flag.value)
    flag.value = 0
    return was_set


def _repeat() -> None:
    for _ in range(MAX_REPEATS):
        if _wake.wait(REPEAT_S):
            return
        with _lock:
            if _state["stopped"]:
                return
            _thread.interrupt_main(signal.SIGINT)


def _handler(signum, frame) -> None:  # noqa: ARG001 - the signal-handler signature
    if _state["stopped"]:
        return
    if not _state["pending"]:
        _state["pending"] = True
        thread = threading.Thread(target=_repeat, name="bsrvh-interrupt", daemon=True)
        _threads.append(thread)
        thread.start()
    if not _state["deferred"]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold a guarded interrupt while the block runs (a library call that would swallow it) and raise it after.

    Examples
    --------
    >>> with deferred():
    ...     x = 1
    """
    _state["deferred"] += 1
    try:
        yield
    finally:
        _state["deferred"] -= 1
    if _state["pending"] and not _state["stopped"] and not _state["deferred"]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def guard() -> Iterator[None]:
    """Install the re-raising SIGINT handler for the duration of a command.

    Installed only where Python's default handler is in place (a shell that started the process with SIGINT
    ignored, ``nohup`` or ``&`` in a script, keeps it ignored) and only in the main thread. The previous handler
    is restored on exit.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main else None
    install = main and previous is signal.default_int_handler
    _state.update(pending=False, stopped=False, deferred=0)
    _wake.clear()
    hook = sys.unraisablehook
    if install:
        signal.signal(signal.SIGINT, _handler)

        def unraisable(info) -> None:
            if not (isinstance(info.exc_value, KeyboardInterrupt) and _state["pending"]):
                hook(info)

        sys.unraisablehook = unraisable
    try:
        yield
    finally:
        stop()
        while _threads:
            _threads.pop().join(timeout=2 * REPEAT_S)
        if install:
            # signal.signal runs a pending (already re-delivered) interrupt through _handler first, which
            # drops it because the guard has stopped
            signal.signal(signal.SIGINT, previous)
            sys.unraisablehook = hook

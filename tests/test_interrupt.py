"""Ctrl-C is never lost: the CLI's SIGINT guard re-delivers an interrupt that a library swallowed.

Before :mod:`analysis.interrupt`, an interrupt that arrived inside CasADi's IPOPT (which turns it into a failed
solve) or inside an llvmlite callback (an "Exception ignored" traceback) was dropped, and ``bsrvh roa`` ran on
for 19-25 s and exited 0 (measured at 4 s and 12 s after the start).
"""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from analysis import interrupt
from tests.signals import python_sigint


@pytest.fixture(autouse=True)
def _terminal_sigint():
    with python_sigint():
        yield


def _swallowing_work(seconds: float) -> str:
    """What CasADi does: catch the interrupt, carry on. Returns how the work ended."""
    try:
        time.sleep(seconds)
    except KeyboardInterrupt:
        pass  # swallowed
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(0.01)
    return "finished"


def _sigint_soon(delay: float = 0.2) -> None:
    threading.Timer(delay, os.kill, args=(os.getpid(), signal.SIGINT)).start()


def test_swallowed_interrupt_is_redelivered():
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt), interrupt.guard():
        _sigint_soon()
        _swallowing_work(5.0)
    assert time.monotonic() - t0 < 0.2 + 1.0 + 4 * interrupt.REPEAT_S  # not the 5 s of the swallowing work
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_an_ignored_sigint_stays_ignored():
    """Started with SIGINT ignored (``nohup``, ``cmd &`` in a script): the guard leaves it so."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with interrupt.guard():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_without_the_guard_the_interrupt_is_lost():
    """The check above can fail: with Python's own handler the same work runs to its end."""
    _sigint_soon()
    assert _swallowing_work(1.0) == "finished"


def test_deferred_block_holds_the_interrupt_until_its_end():
    with pytest.raises(KeyboardInterrupt), interrupt.guard():
        with interrupt.deferred():
            _sigint_soon(0.05)
            time.sleep(0.4)  # not interrupted inside
            inside = "done"
        pytest.fail("deferred() must raise at its end")  # pragma: no cover
    assert inside == "done"


def test_stop_ends_the_redelivery():
    with interrupt.guard():
        try:
            _sigint_soon(0.05)
            time.sleep(2.0)
        except KeyboardInterrupt:
            interrupt.stop()
        time.sleep(4 * interrupt.REPEAT_S)  # no second KeyboardInterrupt here
    assert interrupt.interrupted()

"""SIGINT as a terminal delivers it, whatever the test runner inherited.

A process started in the background by a non-interactive shell (``cmd &``, as CI scripts and pytest-xdist
workers may be) inherits SIGINT *ignored*, and Python then keeps it ignored (no KeyboardInterrupt). The Ctrl-C
tests are about a user at a terminal, so they restore the default disposition: :func:`popen_interruptible` in the
child before it starts Python, :func:`python_sigint` in this process.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
from typing import Iterator


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen_interruptible(argv: list, **kwargs) -> subprocess.Popen:
    """``subprocess.Popen`` with SIGINT at its default in the child (Python installs its handler on start)."""
    return subprocess.Popen(argv, preexec_fn=_default_sigint, **kwargs)


@contextlib.contextmanager
def python_sigint() -> Iterator[None]:
    """Python's own SIGINT handler in this process for the block (restores what was there)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)

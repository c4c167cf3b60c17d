"""Worker processes that end with their parent, and a termination signal read as an
interrupt.

A pool worker (batch runs, a study's runs, figures) calls :func:`bind_to_parent` first:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through ctypes) asks the kernel to kill
  it the moment its parent dies, whatever ended the parent (SIGKILL included);
* everywhere, a daemon thread checks every half second that its parent is still the one
  it started under (``os.getppid()``), and ends the worker otherwise;
* SIGINT is ignored (a terminal's Ctrl-C reaches the whole process group: the parent
  alone handles it and ends the workers) and SIGTERM is the default (end at once);
* its standard output is sent to ``/dev/null``, so that a worker never holds the
  command's stdout open (``armbench mc ... | tee log`` ends with the command).

:func:`terminate_as_interrupt` makes SIGTERM (and SIGHUP) in the main thread raise
:class:`~armbench.util.errors.Interrupted` with the signal's number, so the code on the way
out (storing what finished, marking a folder incomplete) runs as for Ctrl-C, and the
command line exits ``128 + signal``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from armbench.util.errors import Interrupted

__all__ = ["bind_to_parent", "interrupt_line", "terminate_as_interrupt", "PR_SET_PDEATHSIG"]

PR_SET_PDEATHSIG = 1  # linux/prctl.h
POLL_S = 0.5


def _pdeathsig() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return False


def _watch(parent: int) -> None:
    while True:
        time.sleep(POLL_S)
        if os.getppid() != parent:  # re-parented: the parent is gone
            os._exit(1)


def bind_to_parent(parent: int | None = None) -> None:
    """Make this (worker) process end with ``parent`` (default: its parent now). Safe to
    call as a pool's initializer."""
    parent = os.getppid() if parent is None else int(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _pdeathsig()
    if os.getppid() != parent:  # the parent died before the kernel was asked
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="armbench-parent", daemon=True).start()
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            pass
        os.dup2(fd, 1)
        os.close(fd)
    except OSError:  # pragma: no cover - no /dev/null
        pass


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Interrupted` (``signum`` set) in
    the main thread; the previous handlers come back after it. Elsewhere than in the main
    thread it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Interrupted("", signum=signum)

    old: dict[int, Any] = {}
    for s in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if s is not None:
            old[s] = signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def interrupt_line(e: BaseException, resume: str = "") -> tuple[str, int]:
    """(the one line, the exit code) of an interrupt ``e``: ``interrupted`` with the
    signal's name when it was not Ctrl-C, then what was left behind (``e``'s message, or
    ``resume``); exit ``128 + signum`` (130 for Ctrl-C, 143 for SIGTERM)."""
    signum = int(getattr(e, "signum", signal.SIGINT))
    try:
        name = signal.Signals(signum).name
    except ValueError:  # pragma: no cover
        name = f"signal {signum}"
    what = "" if signum == signal.SIGINT else f" ({name})"
    said = str(e) or resume
    return f"interrupted{what}" + (f": {said}" if said else ""), 128 + signum

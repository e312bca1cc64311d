"""Long dense decompositions that Ctrl-C can interrupt.

A LAPACK call (the SVD of a large equilibrium matrix, an ``eigh``) holds the main thread in C for as long as it runs,
and Python handles Ctrl-C only when it returns: tens of seconds for the 10 × 40 strip's equilibrium matrix.
:func:`interruptible` runs such a call on a thread of its own while the main thread waits in short slices.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["INTERRUPTIBLE_SIZE", "abandoned", "interruptible"]

T = TypeVar("T")
#: dense decompositions of at least this many entries run where Ctrl-C can stop waiting for them (a 1000 × 1000
#: SVD takes about a second here; below, the thread would cost more than the wait it saves)
INTERRUPTIBLE_SIZE = 250_000
_abandoned = threading.Event()


def interruptible(fn: Callable[..., T], *args: object, size: int | None = None) -> T:
    """``fn(*args)`` (a dense LAPACK call: SVD, eigh) on a thread of its own while the calling thread waits in
    short slices, so that Ctrl-C (or SIGTERM turned into it) stops the wait at once instead of when LAPACK returns,
    tens of seconds later for a large equilibrium matrix. The call itself cannot be stopped: it is abandoned, runs to
    its end on its daemon thread, and :func:`abandoned` turns true; the command line then ends its process without
    the interpreter's teardown, which would wait for LAPACK's threads. ``size`` (default: the first argument's
    entries) below ``INTERRUPTIBLE_SIZE``, or a caller that is not the main thread, calls ``fn`` directly."""
    n = int(np.size(cast("ArrayLike", args[0]))) if size is None and args else (size or 0)
    if n < INTERRUPTIBLE_SIZE or threading.current_thread() is not threading.main_thread():
        return fn(*args)
    value: list[T] = []
    error: list[BaseException] = []

    def work() -> None:
        try:
            value.append(fn(*args))
        except BaseException as exc:  # handed to the caller
            error.append(exc)

    worker = threading.Thread(target=work, name="tensfem-dense", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.05)
    except BaseException:
        _abandoned.set()
        raise
    if error:
        raise error[0]
    return value[0]


def abandoned() -> bool:
    """Whether an :func:`interruptible` call was left running (its caller interrupted)."""
    return _abandoned.is_set()

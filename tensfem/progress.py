"""Progress of long work: a bar on a terminal, plain lines elsewhere, nothing when quiet.

The library is silent by default; the command line (and the scripts) call :func:`configure` once:

- ``"bar"``: a tqdm bar on stderr with rate and time left (falls back to lines when tqdm is missing);
- ``"lines"``: a plain line on stderr every ``interval`` seconds and at the end (logs, CI, pipes);
- ``"auto"``: ``"bar"`` when stderr is a terminal, else ``"lines"``;
- ``"off"``: nothing.

Work reports through :func:`task`, a context manager whose :class:`Task` is told the value reached
(``update_to``: a time, a load factor) or the items done (``advance``). The environment variable
``TENSFEM_PROGRESS`` (one of the modes) overrides the configured mode, so a batch job can silence a script.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from tqdm import tqdm

__all__ = ["Task", "configure", "mode", "task"]

MODES = ("auto", "bar", "lines", "off")


@dataclass
class _Settings:
    """How :func:`task` reports (:func:`configure` sets it)."""

    mode: str = "off"
    interval: float = 10.0
    stream: TextIO | None = None
    quiet: bool = False


_state = _Settings()


def configure(mode: str = "auto", interval: float = 10.0, stream: TextIO | None = None, quiet: bool = False) -> None:
    """Choose how :func:`task` reports (see the module docstring); ``interval``: seconds between plain lines;
    ``quiet`` (``--quiet``) silences it whatever ``TENSFEM_PROGRESS`` says."""
    if mode not in MODES:
        raise ValueError(f"progress mode must be one of {', '.join(MODES)}, got {mode!r}")
    _state.mode, _state.interval, _state.stream, _state.quiet = mode, float(interval), stream, quiet


def mode() -> str:
    """The mode in force: ``"bar"``, ``"lines"`` or ``"off"``."""
    if _state.quiet:
        return "off"
    m = os.environ.get("TENSFEM_PROGRESS", _state.mode)
    m = m if m in MODES else _state.mode
    if m == "auto":
        stream = _stream()
        m = "bar" if getattr(stream, "isatty", lambda: False)() else "lines"
    if m == "bar":
        try:
            import tqdm  # noqa: F401
        except ImportError:
            m = "lines"
    return str(m)


def _stream() -> TextIO:
    return _state.stream or sys.stderr


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = max(s, 0.0)
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


COUNTED = ("it", "runs", "steps", "cases", "variants", "scenes")


def _bar_format(total: float | None, unit: str) -> str | None:
    """tqdm's own format for counted items (with its rate); a reached value (time, load factor) as ``n/total``."""
    if unit in COUNTED:
        return None
    if total is None:
        return "{desc}: {n:.4g} {unit} [{elapsed}]{postfix}"
    return "{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} {unit} [{elapsed}<{remaining}{postfix}]"


class Task:
    """One piece of work with an optional ``total`` (in ``unit``); see :func:`task`."""

    def __init__(self, desc: str, total: float | None, unit: str, how: str) -> None:
        self.desc, self.total, self.unit, self.how = desc, total, unit, how
        self.value = 0.0
        self.note = ""
        self._t0 = self._last = time.perf_counter()
        self._bar: tqdm[object] | None = None
        if how == "bar":
            from tqdm.auto import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, file=_stream(), leave=True, dynamic_ncols=True,
                             bar_format=_bar_format(total, unit))

    def update_to(self, value: float, note: str = "") -> None:
        """The work has reached ``value`` (a time, a load factor, a count)."""
        self.value, self.note = float(value), note
        if self._bar is not None:
            self._bar.n = min(self.value, self.total) if self.total is not None else self.value
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.refresh()
        elif self.how == "lines" and time.perf_counter() - self._last >= _state.interval:
            self._line()

    def advance(self, n: float = 1, note: str = "") -> None:
        """``n`` more items are done."""
        self.update_to(self.value + n, note)

    def _line(self, final: str = "") -> None:
        now = time.perf_counter()
        self._last = now
        elapsed = now - self._t0
        if self.total:
            frac = min(self.value / self.total, 1.0)
            left = elapsed * (1 - frac) / frac if frac > 0 else math.inf
            pos = f"{100 * frac:3.0f}% ({self.value:.4g}/{self.total:.4g} {self.unit})"
            times = f"{_fmt_s(elapsed)} elapsed" + ("" if final else f", ~{_fmt_s(left)} left")
        else:
            pos, times = f"{self.value:.4g} {self.unit}", f"{_fmt_s(elapsed)} elapsed"
        note = f"; {self.note}" if self.note else ""
        print(f"{self.desc}: {pos}, {times}{note}{final}", file=_stream(), flush=True)

    def close(self, message: str = "") -> None:
        if self._bar is not None:
            if message:
                self._bar.set_postfix_str(message, refresh=False)
            self._bar.close()
        elif self.how == "lines":
            self._line(f" — {message}" if message else " — done")


@contextmanager
def task(desc: str, total: float | None = None, unit: str = "it") -> Iterator[Task]:
    """Report the progress of the work in the block; the task closes (a final line) however the block ends."""
    how = mode()
    t = Task(desc, total if total and math.isfinite(total) and total > 0 else None, unit, how)
    message = ""
    try:
        yield t
    except BaseException as exc:
        message = f"stopped ({type(exc).__name__})"
        raise
    finally:
        if how != "off":
            t.close(message)


@contextmanager
def logging_to_bar() -> Iterator[None]:
    """Route log records through tqdm while bars are drawn, so that ``-v`` lines do not tear a bar."""
    if mode() != "bar":
        yield
        return
    from tqdm.contrib.logging import logging_redirect_tqdm

    with logging_redirect_tqdm():
        yield

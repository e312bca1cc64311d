"""A run's pictures, drawn in helper processes that get ready while the run integrates.

Most of what a run's pictures cost is not drawing but getting ready to draw: importing matplotlib (and pyvista),
loading fonts, VTK's first off-screen render: on the 3D beam scene, about half of what its pictures take in a fresh
process (benchmarks/README.md, "Pictures", from ``benchmarks/pictures.py``). The explicit loop runs on one core. A
:class:`Painter` made before it starts ``processes`` helper processes (two by default) on the cores the loop leaves
idle; each imports the picture libraries the scene needs and draws a small picture of each kind, so that when the
run's pictures come, they are drawn warm, side by side, while the run itself writes its files.

:meth:`Painter.draw` takes a drawing function of :mod:`.plots` or :mod:`.render` and its arguments (it must be
importable by name, its arguments picklable); :meth:`Painter.finish` waits for every picture and raises a helper's
error as the same call would have raised it in the run's own process. A helper draws under the run's numpy error
state and warning filters (a stopped run draws its non-finite frames without numpy's warnings). Where no helper can
start, or one dies, the pictures are drawn in the run's own process instead, as they were before helpers. So are the
pictures not yet finished once the run waits for them and its helpers get less than a third of a core (a loaded
machine starves the helpers' low priority): a helper then costs the run no more than drawing in its own process
would. The starved helpers are stopped, and the temporary files they were writing removed.
``processes=0`` (or the environment variable ``TENSFEM_PICTURE_PROCESSES=0``) draws every picture in the run's own
process.

The helpers are started with ``spawn``: they share nothing with the run (no numba threads, no open files), import
only what the pictures need, run at the lowest priority (the run's own work first), ignore Ctrl-C (the run handles
it and stops them at once: a run interrupted while it waits for its pictures ends without waiting for them), and
leave when the run's process ends, even when it is killed outright.
"""

from __future__ import annotations

import atexit
import contextlib
import glob
import multiprocessing
import os
import signal
import sys
import tempfile
import threading
import time
import types
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ValidationError

if TYPE_CHECKING:
    from ..scene.compose import Composed

__all__ = ["PROCESSES_VARIABLE", "Painter", "picture_libraries"]

PROCESSES_VARIABLE = "TENSFEM_PICTURE_PROCESSES"
LIBRARIES = ("matplotlib", "pyvista")
PICTURE_SUFFIXES = (".png", ".gif")
#: the run, waiting for a picture, looks at its helpers' CPU time this often [s]; a helper drawing at under
#: STARVED_SHARE of a core (its run's priority is higher, and the machine is busy) leaves the picture to the run
WATCH_SECONDS = 0.25
STARVED_SHARE = 0.3


def picture_libraries(c: Composed, plots_enabled: bool) -> tuple[str, ...]:
    """The libraries a dynamic scene's pictures are drawn with; none where it draws none."""
    op = c.scene.output
    if not plots_enabled or not (op["plots"] or (c.wave == "chain" and op["waveplot"])):
        return ()
    return ("matplotlib", "pyvista") if op["plots"] and c.wave == "ccw" and c.structure.dim == 3 else ("matplotlib",)


def _processes(processes: int | None) -> int:
    if processes is not None:
        return max(int(processes), 0)
    raw = os.environ.get(PROCESSES_VARIABLE, "").strip()
    if not raw:
        return 2
    if not raw.isdigit():
        raise ValidationError(PROCESSES_VARIABLE, f"expected a whole number of helper processes ≥ 0, got {raw!r}")
    return int(raw)


def _warm(libraries: tuple[str, ...]) -> None:
    """A helper's start: ignore Ctrl-C (the run stops the helpers), then draw a small picture of each kind the run
    will ask for, so that imports, fonts and the first render are paid while the run integrates."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_leave_with_the_run, name="tensfem-painter-watch", daemon=True).start()
    if hasattr(os, "nice"):
        os.nice(19)  # the run's own work first: a helper draws on a core the run leaves idle
    try:
        with tempfile.TemporaryDirectory(prefix="tensfem-warm-") as tmp:
            _draw_small(Path(tmp), libraries)
    except Exception:  # warming is best effort: a picture that cannot be drawn fails when the run asks for it
        pass
    atexit.register(_exit_now)


def _leave_with_the_run() -> None:
    """A helper whose run was killed (SIGKILL, no shutdown) leaves too, instead of waiting for work forever."""
    parent = multiprocessing.parent_process()
    if parent is not None:
        parent.join()
        os._exit(0)


def _exit_now() -> None:
    """A helper's exit without the interpreter's teardown of matplotlib and VTK, a few tenths of a second the run
    would wait for (its pictures are written and closed by then)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _draw_small(folder: Path, libraries: tuple[str, ...]) -> None:
    """One small picture of each kind the run's pictures are drawn with."""
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.5]])
    members = np.array([[0, 1], [1, 2]])
    if "matplotlib" in libraries:
        from . import plots

        plots.plot_xy([(x[:, 0], x[:, 1], "C0-", "warm")], folder / "xy.png", "x", "y", "warm", marks=[(0.5, "a")])
        snap = dict(t=0.0, x=x[:, :2], fraction=np.array([0.4, 0.6]), boxes=[(0.5, 0.5)])
        plots.plot_lattice_snapshots([snap, snap], members, folder / "snap.png", 1.0, title="warm",
                                     line=np.array([0, 1]))
    if "pyvista" in libraries:
        from .render import render_members

        render_members(x, members, folder / "render.png", scalars=np.array([0.1, 1.0]), log_scale=True,
                       clim=(0.1, 1.0), label="warm", width=200)


Filters = list[tuple[str, str, type[Warning] | tuple[type[Warning], ...], str, int]]
_Job = tuple["Future[object]", Callable[..., object], tuple[object, ...], dict[str, object]]


def _warning_filters() -> Filters:
    """The run's warning filters on built-in categories, as plain values a helper can take (a stopped run ignores
    the RuntimeWarnings of its non-finite last frames: so do the helpers drawing them)."""
    return [(action, _pattern(msg), cat, _pattern(mod), lineno)
            for action, msg, cat, mod, lineno in warnings.filters if getattr(cat, "__module__", "") == "builtins"]


def _pattern(p: object) -> str:
    """A filter's message or module regex as its source text ("" for none)."""
    return str(getattr(p, "pattern", p) or "")


def _drawn(fn: Callable[..., object], args: tuple[object, ...], kwargs: dict[str, object],
           errstate: Mapping[str, object], filters: Filters) -> object:
    """``fn(*args, **kwargs)`` in a helper, under the run's numpy error state and warning filters."""
    with np.errstate(**errstate), warnings.catch_warnings():  # type: ignore[arg-type]
        warnings.resetwarnings()
        for action, msg, cat, mod, lineno in reversed(filters):
            warnings.filterwarnings(action, msg, cat, mod, lineno)  # type: ignore[arg-type]
        return fn(*args, **kwargs)


@contextmanager
def _main_module_hidden() -> Iterator[None]:
    """Start processes without the caller's main script: ``spawn`` runs the script that started the run again in
    each new process (as ``__mp_main__``), and a user's script without an ``if __name__ == "__main__":`` guard would
    integrate its whole run there once more. The helpers need nothing of it: they draw with tensfem's functions."""
    main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


def _remove_temporaries(args: tuple[object, ...], kwargs: dict[str, object]) -> None:
    """Remove what a killed helper left of the pictures it was writing: the temporary files that
    :func:`~tensfem.formats.files.atomic_path` makes beside each picture (".NAME.*"), for every path argument."""
    for a in (*args, *kwargs.values()):
        if isinstance(a, (str, os.PathLike)) and Path(a).suffix in PICTURE_SUFFIXES:
            final = Path(a)
            for tmp in final.parent.glob(f".{glob.escape(final.name)}.*"):
                with contextlib.suppress(OSError):
                    tmp.unlink()


class _CpuWatch:
    """How much of a core the busiest helper got since the last look (Linux: /proc/PID/stat; elsewhere nothing is
    known and no helper counts as starved)."""

    def __init__(self, pids: Sequence[int]) -> None:
        self.pids = list(pids)
        self.t, self.cpu = time.monotonic(), self._seconds()
        self.seen_starved = False

    def _seconds(self) -> list[float] | None:
        try:
            tick = os.sysconf("SC_CLK_TCK")
            out = []
            for pid in self.pids:  # utime and stime: fields 14 and 15, after the command's parenthesis
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                out.append((int(fields[11]) + int(fields[12])) / tick)
            return out
        except (OSError, ValueError, IndexError, AttributeError):
            return None

    def look(self) -> None:
        """Set ``seen_starved`` when every helper got under ``STARVED_SHARE`` of a core since the last look (a
        loaded machine starves them all alike); it stays set."""
        t, cpu = time.monotonic(), self._seconds()
        if cpu is None or self.cpu is None or len(cpu) != len(self.cpu) or not cpu:
            return
        share = max(b - a for a, b in zip(self.cpu, cpu, strict=True)) / max(t - self.t, 1e-9)
        self.t, self.cpu = t, cpu
        self.seen_starved = self.seen_starved or share < STARVED_SHARE


def _nothing() -> None:
    """A task whose only purpose is to start a helper now rather than at the first picture."""


class Painter:
    """Draws pictures in warm helper processes (see the module's docstring); a context manager that stops them."""

    def __init__(self, libraries: Sequence[str] = ("matplotlib",), processes: int | None = None) -> None:
        unknown = set(libraries) - set(LIBRARIES)
        if unknown:
            raise ValueError(f"Painter: unknown picture libraries {sorted(unknown)}; known: {list(LIBRARIES)}")
        self.libraries = tuple(dict.fromkeys(libraries))
        self._jobs: list[_Job] = []
        self._pool: ProcessPoolExecutor | None = None
        self._n = n = _processes(processes)
        if n == 0 or multiprocessing.current_process().daemon:  # a daemonic process may not start processes
            return
        try:
            with _main_module_hidden():
                self._pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                                                 initializer=_warm, initargs=(self.libraries,))
                for _ in range(n):  # one task each: every helper starts (and warms) now, and none later
                    self._pool.submit(_nothing)
        except (OSError, RuntimeError):  # no processes here (a sandbox, a closing interpreter): draw in-process
            self._shutdown()

    @property
    def processes(self) -> int:
        """How many helpers draw (0: the run's own process draws)."""
        return self._n if self._pool is not None else 0

    def draw(self, fn: Callable[..., object], /, *args: object, **kwargs: object) -> None:
        """Draw ``fn(*args, **kwargs)`` in a helper (in this process where there is none); its errors come from
        :meth:`finish`."""
        if self._pool is not None:
            try:
                fut = self._pool.submit(_drawn, fn, args, kwargs, np.geterr(), _warning_filters())
                self._jobs.append((fut, fn, args, kwargs))
                return
            except (BrokenProcessPool, RuntimeError):  # a helper died: this picture and the next ones in-process
                self._shutdown()
        fn(*args, **kwargs)

    def finish(self) -> None:
        """Wait for every picture drawn so far; raise the first error of a drawing function; draw here what a
        helper that died did not, and what starved helpers have not finished (see :meth:`_wait`). The helpers are
        stopped; if this wait is interrupted (Ctrl-C), at once."""
        jobs, self._jobs = self._jobs, []
        taken: list[_Job] = []
        watch = _CpuWatch(self._pids())
        try:
            for job in jobs:
                if self._wait(job, watch):
                    taken.append(job)
        except BaseException:
            self._stop(jobs)
            raise
        if any(not fut.done() for fut, *_ in taken):
            self._stop(taken)  # a starved helper still drawing a picture the run has drawn: it must not write later
        else:
            self._shutdown()

    def _wait(self, job: _Job, watch: _CpuWatch) -> bool:
        """The picture of ``job``, drawn by its helper or here. Here when its helper died, and when the helpers,
        while the run waits, get less than ``STARVED_SHARE`` of a core (a loaded machine at the helpers' low
        priority): then the run, which has nothing else to do, is the faster painter, of this picture and of every
        one after it. The same function gives the same bytes, and both write atomically. True when the run took over
        a picture a helper may have begun."""
        fut, fn, args, kwargs = job
        while not watch.seen_starved:
            try:
                fut.result(timeout=WATCH_SECONDS)
                return False
            except TimeoutError:
                watch.look()
            except BrokenProcessPool:
                fn(*args, **kwargs)
                return False
        if fut.done() and not fut.cancelled() and not isinstance(fut.exception(), BrokenProcessPool):
            fut.result()  # finished meanwhile (its error, if any, is the drawing function's)
            return False
        begun = not fut.cancel() and not fut.done()
        fn(*args, **kwargs)
        return begun

    def _pids(self) -> list[int]:
        pool = self._pool
        return list(getattr(pool, "_processes", None) or ()) if pool is not None else []

    def _stop(self, jobs: Sequence[_Job]) -> None:
        """Stop the helpers now (SIGKILL: a starved or busy helper would finish its picture first), then remove
        the temporary files of the pictures they were writing; their finished pictures are whole (atomic)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        for proc in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(OSError, ValueError):
                proc.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        for fut, _fn, args, kwargs in jobs:
            if not fut.done() or fut.cancelled() or fut.exception() is not None:
                _remove_temporaries(args, kwargs)

    def _shutdown(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> Painter:
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None, tb: types.TracebackType | None
                 ) -> None:
        """:meth:`finish`; on an error (Ctrl-C included), the pictures not yet finished are left out and the helpers
        stopped at once, with their temporary files removed: no helper writes after the run has ended."""
        if kind is None:
            self.finish()
        else:
            jobs, self._jobs = self._jobs, []
            self._stop(jobs)

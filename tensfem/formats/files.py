"""Atomic output files: every file is written under a temporary name in its folder, then renamed.

A killed run therefore never leaves a half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..documents import Value

__all__ = ["atomic_path", "write_csv", "write_json", "write_text"]


def _umask() -> int:
    mask = os.umask(0o022)  # the only portable way to read it is to set it; put it straight back
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds."""
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a file should get the modes open() would give it
    try:
        yield Path(tmp)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def _jsonable(v: object) -> Value:
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def write_json(path: str | os.PathLike[str], data: Mapping[str, Value]) -> Path:
    """JSON with numpy scalars converted and non-finite numbers written as null."""
    return write_text(path, json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n")


def write_csv(path: str | os.PathLike[str], columns: Mapping[str, Sequence[float] | np.ndarray],
              comment: str | None = None) -> Path:
    """Columns of equal length as CSV (the stdlib ``csv`` module, so text cells are quoted as needed) with a header
    row; ``comment`` lines start with '#'. Floats are written with 17 significant digits so that values round-trip
    exactly."""
    names = list(columns)
    arrays = [np.asarray(columns[k]) for k in names]
    n = len(arrays[0]) if arrays else 0
    if any(len(a) != n for a in arrays):
        raise ValueError("write_csv: columns differ in length")
    buf = io.StringIO()
    if comment:
        buf.write("".join(f"# {line}\n" for line in comment.splitlines()))
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    w.writerows([_fmt(a[i]) for a in arrays] for i in range(n))
    return write_text(path, buf.getvalue())


def _fmt(v: object) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(float(v)) else "nan"
    return str(v)


def read_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a CSV with one header row ('#' lines skipped): numeric columns as float arrays, others as str."""
    lines = [ln for ln in Path(path).read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("#")]
    rows = list(csv.reader(lines))
    if not rows:
        raise ValueError("empty file")
    header = [h.strip() for h in rows[0]]
    cells = rows[1:]
    bad = next((i for i, c in enumerate(cells) if len(c) != len(header)), None)
    if bad is not None:
        raise ValueError(f"row {bad + 2} has {len(cells[bad])} fields, the header {len(header)}")
    out: dict[str, np.ndarray] = {}
    for j, h in enumerate(header):
        col = [c[j].strip() for c in cells]
        try:
            out[h] = np.array([float(v) for v in col], dtype=np.float64)
        except ValueError:
            out[h] = np.array(col, dtype=str)
    return out


LOCK = ".tensfem.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


@contextlib.contextmanager
def claimed(folder: str | os.PathLike[str], fresh: bool = True) -> Iterator[Path]:
    """Own ``folder`` for the life of a run: a lock file naming this process (a second run there is refused,
    naming the first's PID; a lock left by a dead process is taken over), and, for a ``fresh`` run, the frames
    and temporary files of an earlier run removed so that they cannot mix with this one's."""
    from ..errors import ValidationError

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    lock = out / LOCK
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666 & ~_umask())
            break
        except FileExistsError:
            try:
                pid = int(lock.read_text().split()[0])
            except (OSError, ValueError, IndexError):
                pid = -1
            if pid > 0 and pid != os.getpid() and _alive(pid):
                raise ValidationError("--out", f"{out} is in use by another tensfem run (PID {pid}); wait for it "
                                               "or choose another folder") from None
            lock.unlink(missing_ok=True)  # a dead run's lock
    else:  # pragma: no cover - lost a race twice
        raise ValidationError("--out", f"{out}: could not take its lock {lock}")
    with os.fdopen(fd, "w") as fh:
        fh.write(f"{os.getpid()}\n")
    try:
        for stale in out.glob(".*.tmp"):  # a killed run's temporaries (ours are not open yet)
            stale.unlink(missing_ok=True)
        if fresh:
            for pattern in ("frames_*.vtu", "frames.pvd", "path_*.vtu", "path.pvd"):
                for old in out.glob(pattern):
                    old.unlink(missing_ok=True)
        yield out
    finally:
        lock.unlink(missing_ok=True)

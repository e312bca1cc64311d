"""Checkpoint files of a scene run: ``DIR/checkpoint.npz``, written atomically, tied to the scene text.

A checkpoint holds the integrator state (positions, velocities, acceleration, the laws' internal state), what the
recorder and the energy audit have kept so far, and the VTU frames already written; a resumed run continues from
it and gives the uninterrupted run's results bit for bit.
"""

from __future__ import annotations

import hashlib
import math
import re
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..documents import Document
from ..dynamics import Checkpoint, Checkpointer, State
from ..dynamics.simulate import ENERGY_COLUMNS, Observer
from ..errors import ValidationError
from ..formats.files import atomic_path
from ..scene.model import Scene

if TYPE_CHECKING:
    from numpy.lib.npyio import NpzFile

__all__ = ["Checkpoints"]

FORMAT = 5  # of checkpoint.npz; 2: format and tensfem version stored; 3: the strain peak as squared lengths;
#            4: the scene hash covers the structure file too; 5: the energy damping removed, the audit's parts
FRAME_NAME = re.compile(r"frames_\d+\.vtu")  # the only files a checkpoint's frame list may name (in its folder)


def scene_hash(scene: Scene) -> str:
    """The scene file's bytes and, for a ``[structure] file``, that file's: editing either between a stop and
    ``--resume`` is refused instead of mixing two structures in one result."""
    p = Path(scene.source)
    h = hashlib.sha256(p.read_bytes() if p.is_file() else scene.name.encode())
    if scene.structure.get("source") == "file":
        f = scene.folder / str(scene.structure["file"])
        h.update(f.read_bytes() if f.is_file() else b"")
    return h.hexdigest()


def _digest(arrays: Document) -> str:
    """SHA-256 of every array of a checkpoint, by name: a checkpoint edited or damaged after it was written is
    refused (a state moved by hand would resume into a result that is not the run's)."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


class Checkpoints:
    """Where a run's checkpoint lives, the one it resumes from (``loaded``), and the observer that writes it."""

    def __init__(self, scene: Scene, out: Path, every: int | None, resume: bool) -> None:
        self.path = out / "checkpoint.npz"
        self.every = every
        self.scene_hash = scene_hash(scene)
        self.loaded: Checkpoint | None = None
        self.frames: list[tuple[float, str]] = []
        if resume:
            if not self.path.is_file():
                raise ValidationError("--resume", f"no checkpoint at {self.path}")
            self.loaded, self.frames = self._load()

    def _load(self) -> tuple[Checkpoint, list[tuple[float, str]]]:
        """Read and validate the checkpoint (format version, scene, tensfem version, shapes, step in range)."""
        try:
            with np.load(self.path, allow_pickle=False) as z:
                return self._validated(z)
        except ValidationError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise ValidationError("--resume", f"{self.path} is damaged and cannot be resumed from "
                                              f"({type(exc).__name__}: {exc}); rerun without --resume") from None

    def _validated(self, z: NpzFile) -> tuple[Checkpoint, list[tuple[float, str]]]:
        self._check_header(z)
        fields = [str(f) for f in z["fields"]]
        state = State(float(z["t"]), z["x"], z["v"], z["a"] if bool(z["has_a"]) else None, int(z["n_force"]),
                      z["law_state"], z["peak"] if bool(z["has_peak"]) else None,
                      z["damped"] if bool(z["has_damped"]) else None, float(z["driven"]))
        ck = Checkpoint(int(z["k"]), state, float(z["dt"]), str(z["scheme"]), int(z["n_steps_total"]),
                        [float(t) for t in z["record_t"]], {f: list(z[f"data_{f}"]) for f in fields},
                        [float(t) for t in z["energy_t"]], [tuple(e) for e in z["energy"]],
                        float(z["energy0"]), float(z["energy_drift"]))
        bad = ValidationError
        if not 0 <= ck.k < ck.n_steps_total:
            raise bad("--resume", f"{self.path}: step {ck.k} is outside the run's 0 … {ck.n_steps_total - 1}")
        if not (math.isfinite(state.t) and state.t >= 0):
            raise bad("--resume", f"{self.path}: t = {state.t!r} s at step {ck.k}")
        # the state's shapes, finiteness, law state and energies are checked against the model by simulate
        frames = [(float(t), str(f)) for t, f in zip(z["frame_t"], z["frame_file"], strict=True)]
        self._check_frames(frames, ck)
        return ck, frames

    def _check_header(self, z: NpzFile) -> None:
        """Format, digest, scene (and structure file) and tensfem version of a checkpoint."""
        from .. import __version__

        bad = ValidationError
        version = int(z["format"]) if "format" in z.files else 0
        if version != FORMAT:
            raise bad("--resume", f"{self.path} has checkpoint format {version}, this tensfem writes {FORMAT}")
        if str(z["digest"]) != _digest({k: z[k] for k in z.files if k != "digest"}):
            raise bad("--resume", f"{self.path} was changed after it was written (its digest does not match)")
        if str(z["scene_hash"]) != self.scene_hash:
            raise bad("--resume", f"{self.path} was written for another scene or structure file")
        if str(z["tensfem"]) != __version__:
            raise bad("--resume", f"{self.path} was written by tensfem {z['tensfem']}, this is {__version__}")

    def _check_frames(self, frames: list[tuple[float, str]], ck: Checkpoint) -> None:
        """The frame list names only this run's own frame files, in its folder, at times up to the checkpoint's."""
        for t, name in frames:
            if not FRAME_NAME.fullmatch(name):
                raise ValidationError("--resume", f"{self.path}: its frame list names {name!r}, not a frame file of "
                                                  "this run's folder")
            if not (math.isfinite(t) and 0 <= t <= ck.state.t):
                raise ValidationError("--resume", f"{self.path}: a frame at t = {t!r} s, outside 0 … "
                                                  f"{ck.state.t:.6g} s")

    def observers(self, frames: Callable[[], list[tuple[float, str]]] | None = None) -> list[Observer]:
        """The checkpoint writer (none without ``every``); ``frames()`` gives the VTU frames written so far."""
        if not self.every:
            return []

        from .. import __version__

        def save(ck: Checkpoint) -> None:
            fr = frames() if frames is not None else []
            s = ck.state
            arrays: Document = dict(
                k=ck.k, t=s.t, x=s.x, v=s.v, a=s.a if s.a is not None else np.zeros(0), has_a=s.a is not None,
                n_force=s.n_force, law_state=s.law_state, has_peak=s.peak is not None,
                has_damped=s.damped is not None, damped=s.damped if s.damped is not None else np.zeros(0),
                driven=s.driven,
                peak=s.peak if s.peak is not None else np.zeros(0), dt=ck.dt, scheme=ck.scheme,
                n_steps_total=ck.n_steps_total,
                energy0=ck.energy0, energy_drift=ck.energy_drift, scene_hash=self.scene_hash, format=FORMAT,
                tensfem=__version__,
                fields=np.array(sorted(ck.records)), record_t=np.array(ck.record_t), energy_t=np.array(ck.energy_t),
                energy=np.array(ck.energy).reshape(-1, len(ENERGY_COLUMNS)),
                frame_t=np.array([f[0] for f in fr], dtype=float), frame_file=np.array([f[1] for f in fr], dtype=str))
            for f in ck.records:
                arrays[f"data_{f}"] = np.array(ck.records[f])
            arrays["digest"] = _digest({k: np.asarray(v) for k, v in arrays.items()})
            with atomic_path(self.path) as tmp:
                with tmp.open("wb") as fh:
                    np.savez(fh, **arrays)

        return [Checkpointer(self.every, save)]

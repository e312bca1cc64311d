"""``tensfem run SCENE --out DIR`` and ``tf.run_scene``: build → solve → analyse → write, for every kind alike.

:func:`run_scene` composes the scene (:mod:`.compose`: the structure with its laws and supports), then hands it to
the run of the kind its ``[analysis] type`` names (:mod:`.kinds`), which solves, analyses (:mod:`tensfem.analysis`)
and writes only what the scene asks for. The run owns its folder while it lasts; nothing is written when the scene
cannot be built, and nothing at all without a folder (``out=None``: the kind's ``solve``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

from ..documents import Document
from ..errors import ValidationError
from ..formats.files import claimed
from ..scene.compose import Composed, compose
from ..scene.kinds import AnalysisKind, RunRequest, SceneResult
from ..scene.model import Scene, load_scene
from .checkpoint import Checkpoints

__all__ = ["SceneResult", "run_kind", "run_scene"]


def run_scene(scene: Scene | str | Path, out: str | Path | None = None,
              progress: Callable[[float], None] | None = None, plots_enabled: bool = True,
              checkpoint_every: int | None = None, resume: bool = False) -> SceneResult:
    """Run a scene (or a scene file) and return its :class:`SceneResult`: the summary and the solver's typed
    result (the static path, or the dynamic trajectory).

    With ``out`` the run writes everything its scene asks for into that folder, which it owns while it lasts
    (:func:`.files.claimed`: a lock, and a fresh run clears an earlier run's frames). ``out=None`` writes nothing:
    a notebook's run, the same numbers without the files and pictures. ``checkpoint_every`` steps a checkpoint,
    ``resume`` continues from it (kinds that declare ``checkpoints``); the checkpoint is removed once a run has
    reached its end and written everything, and a stopped run keeps it. ``progress`` gets what the kind's
    ``progress`` says (the time of a dynamic run, the load factor of a static one) as the run advances.
    """
    scene = scene if isinstance(scene, Scene) else load_scene(scene)
    return run_kind(scene, scene.kind, out, progress, plots_enabled, checkpoint_every, resume)


def run_kind(scene: Scene, kind: AnalysisKind, out: str | Path | None = None,
             progress: Callable[[float], None] | None = None, plots_enabled: bool = True,
             checkpoint_every: int | None = None, resume: bool = False, fresh: bool = True) -> SceneResult:
    """Run ``kind`` on ``scene`` (its own kind, or another that reads the same structure: ``tensfem analyze``);
    ``fresh=False`` keeps an earlier run's frames in ``out`` (an analysis written beside a run)."""
    if (checkpoint_every or resume) and not kind.checkpoints:
        raise scene.error("--checkpoint-every/--resume", f"{kind.name} runs are not checkpointed (only "
                                                         "dynamic ones are)")
    if out is None:
        return _solve(scene, kind, progress, bool(checkpoint_every or resume))
    out = Path(out)
    ck = Checkpoints(scene, out, checkpoint_every, resume) if kind.checkpoints else None
    t0 = time.perf_counter()
    composed = compose(scene)
    if kind.extras is not None:
        kind.resolve("extras")(composed, plots_enabled)
    run = kind.resolve("run")
    build_s = time.perf_counter() - t0
    with claimed(out, fresh=fresh and not resume):
        result = _result(scene, kind, run(RunRequest(scene, composed, out, progress, plots_enabled, ck, build_s)),
                         out, composed)
        if ck is not None and result.success:
            ck.path.unlink(missing_ok=True)
        return result


def _solve(scene: Scene, kind: AnalysisKind, progress: Callable[[float], None] | None, checkpointed: bool
           ) -> SceneResult:
    if kind.solve is None:
        raise ValidationError("out", f"{kind.name} runs need a folder to write into (this kind has no solve)")
    if checkpointed:
        raise ValidationError("out", "a checkpointed run needs a folder for its checkpoint")
    t0 = time.perf_counter()
    composed = compose(scene)
    solve = kind.resolve("solve")
    return _result(scene, kind, solve(RunRequest(scene, composed, None, progress, False, None,
                                                 time.perf_counter() - t0)), None, composed)


def _result(scene: Scene, kind: AnalysisKind, got: SceneResult | Document, out: Path | None,
            composed: Composed) -> SceneResult:
    """A kind's return, a result or just a summary, as a SceneResult (with the structure the run built)."""
    if isinstance(got, SceneResult):
        return dataclasses.replace(got, structure=got.structure or composed.structure)
    return SceneResult(scene, kind.name, got, out=out, structure=composed.structure)

"""``tensfem run SCENE --out DIR``: build → solve → analyse → write, for every kind of analysis alike.

:func:`run_scene` composes the scene (:mod:`.compose`: the structure with its laws and supports), then hands it to
the run of the kind its ``[analysis] type`` names (:mod:`.kinds`), which solves, analyses (:mod:`tensfem.analysis`)
and writes only what the scene asks for. The run owns its folder while it lasts; nothing is written when the scene
cannot be built.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .checkpoint import Checkpoints
from .compose import compose
from .files import claimed
from .kinds import AnalysisKind, RunRequest
from .scene import Scene, load_scene

__all__ = ["run_kind", "run_scene"]


def run_scene(scene: Scene | str | Path, out: str | Path, progress: Callable[[float], None] | None = None,
              plots_enabled: bool = True, checkpoint_every: int | None = None, resume: bool = False
              ) -> dict[str, Any]:
    """Run a scene (or a scene file) into ``out`` and return the summary it wrote.

    ``out`` is owned by the run while it lasts (:func:`.files.claimed`: a lock, and a fresh run clears an earlier
    run's frames). ``checkpoint_every`` steps a checkpoint, ``resume`` continues from it (kinds that declare
    ``checkpoints``); the checkpoint is removed once a run has reached its end and written everything, and a
    stopped run keeps it. ``progress`` gets what the kind's ``progress`` says (the time of a dynamic run, the load
    factor of a static one) as the run advances.
    """
    scene = scene if isinstance(scene, Scene) else load_scene(scene)
    return run_kind(scene, scene.kind, out, progress, plots_enabled, checkpoint_every, resume)


def run_kind(scene: Scene, kind: AnalysisKind, out: str | Path, progress: Callable[[float], None] | None = None,
             plots_enabled: bool = True, checkpoint_every: int | None = None, resume: bool = False,
             fresh: bool = True) -> dict[str, Any]:
    """Run ``kind`` on ``scene`` (its own kind, or another that reads the same structure: ``tensfem analyze``);
    ``fresh=False`` keeps an earlier run's frames in ``out`` (an analysis written beside a run)."""
    out = Path(out)
    if (checkpoint_every or resume) and not kind.checkpoints:
        raise scene.error("--checkpoint-every/--resume", f"{kind.name} runs are not checkpointed (only "
                                                         "dynamic ones are)")
    ck = Checkpoints(scene, out, checkpoint_every, resume) if kind.checkpoints else None
    t0 = time.perf_counter()
    composed = compose(scene)
    if kind.extras is not None:
        kind.resolve("extras")(composed, plots_enabled)
    run = kind.resolve("run")
    build_s = time.perf_counter() - t0
    with claimed(out, fresh=fresh and not resume):
        summary: dict[str, Any] = run(RunRequest(scene, composed, out, progress, plots_enabled, ck, build_s))
        if ck is not None and summary.get("status") == 0:
            ck.path.unlink(missing_ok=True)
        return summary

"""``tensfem run SCENE --out DIR``: build → solve → analyse → write, for static and dynamic scenes alike.

:func:`run_scene` composes the scene (:mod:`.compose`: the structure with its laws and supports), then hands it to
the analysis its ``[analysis] type`` names (:mod:`.static_run` or :mod:`.dynamic_run`), each of which solves,
analyses (:mod:`tensfem.analysis`) and writes only what the scene asks for. Nothing is written when the scene
cannot be built.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .checkpoint import Checkpoints
from .compose import Composed, compose
from .extras import require
from .files import claimed
from .painter import picture_libraries
from .scene import Scene

__all__ = ["run_scene"]


def _check_extras(c: Composed, plots_enabled: bool) -> None:
    """What the scene asks for that an optional extra provides, before any work starts."""
    if not c.scene.is_static and c.scene.integrator.get("backend") in ("numba", "numba-parallel"):
        require("numba", f"{c.scene.source}: [integrator] backend = {c.scene.integrator['backend']!r}")
    if not c.scene.is_static and "pyvista" in picture_libraries(c, plots_enabled):
        require("pyvista", f"{c.scene.source}: the 3D picture of [output] plots (or run with --no-plots)")


def run_scene(scene: Scene, out: str | Path, progress: Callable[[float], None] | None = None,
              plots_enabled: bool = True, checkpoint_every: int | None = None, resume: bool = False
              ) -> dict[str, Any]:
    """Run a scene into ``out``, which the run owns while it lasts (:func:`.files.claimed`: a lock, and a fresh run
    clears an earlier run's frames); ``checkpoint_every`` steps a checkpoint, ``resume`` continues from it (dynamic
    scenes). The checkpoint is removed once a run has reached its end and written everything; a stopped run keeps
    it. ``progress`` gets the time (dynamic) or the load factor (static) as the run advances."""
    out = Path(out)
    if scene.is_static and (checkpoint_every or resume):
        raise scene.error("--checkpoint-every/--resume", "only dynamic scenes are checkpointed")
    ck = Checkpoints(scene, out, checkpoint_every, resume) if not scene.is_static else None
    t0 = time.perf_counter()
    composed = compose(scene)
    _check_extras(composed, plots_enabled)
    build_s = time.perf_counter() - t0
    with claimed(out, fresh=not resume):
        if scene.is_static:
            from .static_run import run_static

            step_cb = (lambda k, lam: progress(lam)) if progress is not None else None
            return run_static(composed, out, step_cb, plots_enabled, build_s)
        from .dynamic_run import run_dynamic

        assert ck is not None
        summary = run_dynamic(composed, out, progress, plots_enabled, ck, build_s)
        if summary.get("status") == 0:
            ck.path.unlink(missing_ok=True)
        return summary

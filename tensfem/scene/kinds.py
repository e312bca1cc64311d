"""The registry of analysis kinds: what ``[analysis] type`` may name (docs/scenes.md, docs/design.md).

A kind declares, in one :class:`AnalysisKind` object, the tables its scenes may hold beside the common ones
(:data:`COMMON_SECTIONS`), which of them it requires, the keys of its ``[output]`` table, checks across tables, and
its run: a callable, or a ``"module:attribute"`` reference loaded when a scene of that kind runs, so that declaring
a kind imports none of its solvers. The scene parser, the runner, the CLI, sweeps and checkpoints learn of kinds
here and nowhere else.

The built-in kinds (``static``, ``dynamic``, ``self_stress``) are registered by :mod:`.scene`. Other packages add
kinds through the entry-point group ``tensfem.analyses`` (read with :mod:`importlib.metadata`, as pytest's plugins
and meshio's formats are): each entry point names an :class:`AnalysisKind`::

    # pyproject.toml of a plug-in package
    [project.entry-points."tensfem.analyses"]
    toy = "toy_kind:KIND"
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..dynamics import Trajectory
from ..errors import ValidationError
from ..statics import EquilibriumPath
from ..structure import Structure
from .schema import Spec

if TYPE_CHECKING:
    from ..bloch import Dispersion
    from ..modal import FrequencyPath, Modes
    from ..runs.checkpoint import Checkpoints
    from .compose import Composed
    from .model import Scene

__all__ = ["COMMON_SECTIONS", "ENTRY_POINT_GROUP", "AnalysisKind", "RunRequest", "SceneResult", "Section",
           "analysis_kind", "analysis_kinds", "register"]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "tensfem.analyses"
#: the tables every scene may hold, whatever its kind
COMMON_SECTIONS = ("scene", "structure", "laws", "analysis", "support", "load", "cluster", "output")


@dataclass(frozen=True)
class Section:
    """One table a kind's scenes may hold: its spec; ``required``; ``array`` for ``[[name]]`` tables (``single``:
    one ``[name]`` table is accepted for an array too); ``switch``: a table whose presence turns something on
    (``[gravity]``, ``[ground]``): left out, it parses to an empty mapping instead of its defaults."""

    spec: Spec
    required: bool = False
    array: bool = False
    single: bool = False
    switch: bool = False


@dataclass(frozen=True)
class RunRequest:
    """What a kind's run gets: the scene, its built structure, the folder it owns (claimed by the runner), and
    the run's options. The run writes only into ``out`` (None: a kind's ``solve``, which writes nothing) and
    returns a :class:`SceneResult`, or just its summary (JSON-able; ``status`` 0 when it reached its end,
    ``message`` saying how it ended)."""

    scene: Scene
    composed: Composed
    out: Path | None
    progress: Callable[[float], None] | None = None
    plots_enabled: bool = True
    checkpoints: Checkpoints | None = None
    build_s: float = 0.0


@dataclass(frozen=True)
class SceneResult:
    """What a scene's run gives back (``tf.run_scene``): its summary — the very ``summary.json`` a run into a
    folder writes — and the solver's own typed result, the path of a static scene, the trajectory of a dynamic
    one (the recorded frames, the energy history) or the modes of a modal one; ``out`` is where it wrote (None:
    nothing written); ``structure`` the structure the run built, with its named sets."""

    scene: Scene
    kind: str
    summary: Mapping[str, Any]
    path: EquilibriumPath | None = None
    trajectory: Trajectory | None = None
    modes: Modes | None = None
    frequency_path: FrequencyPath | None = None  # a static scene's frequencies along its path ([modal] along_path)
    dispersion: Dispersion | None = None  # a dispersion scene's bands
    out: Path | None = None
    structure: Structure | None = None  # the structure as the run built it (laws, supports, named sets)

    @property
    def status(self) -> int:
        return int(self.summary.get("status", 0))

    @property
    def message(self) -> str:
        return str(self.summary.get("message", ""))

    @property
    def success(self) -> bool:
        """Whether the run reached its end (a static path may also end at a terminal event)."""
        return bool(self.summary.get("success", self.status == 0))


Runner = Callable[[RunRequest], "SceneResult | dict[str, Any]"]


@dataclass(frozen=True)
class AnalysisKind:
    """One kind of analysis (see the module docstring).

    Attributes
    ----------
    name : the ``[analysis] type`` value
    description : one line, for ``tensfem kinds`` and docs/scenes.md
    run : the run, or ``"module:attribute"`` naming it
    solve : the run without any file (``tf.run_scene(scene, out=None)``); None when the kind has none
    sections : tables beside :data:`COMMON_SECTIONS`, by name
    output : the keys of its ``[output]`` table
    check : checks across tables, given the parsed scene (raise ``scene.error(key, problem)``)
    describe : the CLI's lines about a finished run, from its summary (default: its message)
    estimate : expected ``{"memory": bytes, "seconds": s}`` of a run, for sweeps (default: unknown)
    extras : refuses, before any work, what needs an optional package that is missing
    checkpoints : whether runs can be checkpointed and resumed (``--checkpoint-every``, ``--resume``)
    progress : what the progress callback receives ("time [s]", "load factor", or "" for none)
    """

    name: str
    description: str
    run: Runner | str
    solve: Runner | str | None = None
    sections: Mapping[str, Section] = field(default_factory=dict)
    output: Spec = field(default_factory=dict)
    check: Callable[[Scene], None] | None = None
    describe: Callable[[Scene, Mapping[str, Any]], str] | str | None = None
    estimate: Callable[[Composed], dict[str, float]] | str | None = None
    extras: Callable[[Composed, bool], None] | str | None = None
    checkpoints: bool = False
    progress: str = ""

    def resolve(self, what: str) -> Any:
        """The callable behind ``run``, ``solve``, ``describe``, ``estimate`` or ``extras`` (importing its
        module)."""
        ref = getattr(self, what)
        if not isinstance(ref, str):
            return ref
        module, _, attr = ref.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ValidationError(f"analysis kind {self.name!r}", f"cannot load its {what} {ref!r}: {exc}") from None


_BUILT_IN: dict[str, AnalysisKind] = {}
_PLUGGED: dict[str, AnalysisKind] | None = None


def register(kind: AnalysisKind) -> AnalysisKind:
    """Register a built-in kind (tensfem's own; other packages use the entry-point group)."""
    _BUILT_IN[kind.name] = kind
    return kind


def _plugged() -> dict[str, AnalysisKind]:
    """The kinds of installed plug-ins, read once per process; a broken plug-in is skipped with a warning."""
    global _PLUGGED
    if _PLUGGED is None:
        _PLUGGED = {}
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            try:
                kind = ep.load()
            except Exception as exc:  # a plug-in that fails to import must not break tensfem's own kinds
                log.warning("analysis kind %r (%s) failed to load: %s", ep.name, ep.value, exc)
                continue
            if not isinstance(kind, AnalysisKind) or kind.name in _BUILT_IN:
                log.warning("entry point %r (%s) is not a new AnalysisKind; skipped", ep.name, ep.value)
                continue
            _PLUGGED[kind.name] = kind
    return _PLUGGED


#: the module that registers tensfem's own kinds, beside the schemas of the tables they read
BUILT_IN_MODULE = "tensfem.scene.model"


def analysis_kinds() -> dict[str, AnalysisKind]:
    """Every kind, tensfem's own first, then the plug-ins' in entry-point order."""
    if not _BUILT_IN:
        importlib.import_module(BUILT_IN_MODULE)  # registers them (it imports this module first)
    return {**_BUILT_IN, **_plugged()}


def analysis_kind(name: str) -> AnalysisKind:
    kinds = analysis_kinds()
    if name not in kinds:
        raise ValidationError("[analysis] type", f"unknown kind {name!r}; use {', '.join(map(repr, kinds))}")
    return kinds[name]


def reset_plugins() -> None:
    """Forget the plug-ins read so far (tests that install one)."""
    global _PLUGGED
    _PLUGGED = None

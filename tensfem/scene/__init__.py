"""The scene language: the schema toolkit (``schema``, its lowest module), the registry of analysis kinds
(``kinds``), of builders and laws (``registry``), the validated scene model and its parser (``model``), and the
composition of a scene into the structure and problem it describes (``compose``)."""

from .kinds import AnalysisKind, RunRequest, SceneResult, Section, analysis_kind, analysis_kinds
from .model import SCENES_DIR, Scene, load_scene, parse_scene, shipped_scene, shipped_scenes
from .schema import SceneError

__all__ = ["SCENES_DIR", "AnalysisKind", "RunRequest", "Scene", "SceneError", "SceneResult", "Section",
           "analysis_kind", "analysis_kinds", "load_scene", "parse_scene", "shipped_scene", "shipped_scenes"]

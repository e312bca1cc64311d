"""Static path-following (load control, displacement control, arc-length) on the core's tangent, with events."""

from .controllers import ArcLength, Controller, DisplacementControl, LoadControl
from .events import (
    CableSlack,
    DisplacementReaches,
    Event,
    LoadFactorReaches,
    MemberForceReaches,
    PathEvent,
    PathPoint,
    ReactionReaches,
)
from .path import EquilibriumPath, settle, settled, trace_path
from .problem import StaticProblem
from .relax import Relaxed, relax
from .schedule import trace_schedule

__all__ = ["ArcLength", "CableSlack", "Controller", "DisplacementControl", "DisplacementReaches",
           "EquilibriumPath", "Event", "LoadControl", "LoadFactorReaches", "MemberForceReaches", "PathEvent",
           "PathPoint", "ReactionReaches", "Relaxed", "StaticProblem", "relax", "settle", "settled", "trace_path",
           "trace_schedule"]

"""Static path-following (load control, displacement control, arc-length) on the core's tangent."""

from .path import ArcLength, DisplacementControl, EquilibriumPath, LoadControl, PathEvent, trace_path
from .problem import StaticProblem

__all__ = ["ArcLength", "DisplacementControl", "EquilibriumPath", "LoadControl", "PathEvent", "StaticProblem",
           "trace_path"]

"""Explicit impact dynamics on the core's member kernels: models, integrators, stable step, simulate."""

from .integrators import INTEGRATORS, SplitScheme, get_integrator
from .model import ChainModel, Model, TrussModel
from .simulate import Observer, Trajectory, simulate, simulate_reference
from .timestep import critical_time_step

__all__ = ["INTEGRATORS", "ChainModel", "Model", "Observer", "SplitScheme", "Trajectory", "TrussModel",
           "critical_time_step", "get_integrator", "simulate", "simulate_reference"]

"""Explicit impact dynamics on the core's member kernels: the model, integrators, steppers, stable step,
observers and simulate."""

from ..loading import gravity_force
from .devices import Damping, Ground, Striker, with_striker
from .integrators import INTEGRATORS, SplitScheme, State, get_integrator
from .model import TrussModel
from .simulate import (
    Checkpoint,
    Checkpointer,
    FrameWriter,
    Observer,
    Progress,
    Recorder,
    Trajectory,
    simulate,
    simulate_reference,
)
from .steppers import NumbaStepper, NumpyStepper, fused_available, make_stepper
from .timestep import critical_time_step

__all__ = [
    "INTEGRATORS",
    "Checkpoint",
    "Checkpointer",
    "Damping",
    "FrameWriter",
    "Ground",
    "NumbaStepper",
    "NumpyStepper",
    "Observer",
    "Progress",
    "Recorder",
    "SplitScheme",
    "State",
    "Striker",
    "Trajectory",
    "TrussModel",
    "critical_time_step",
    "fused_available",
    "get_integrator",
    "gravity_force",
    "make_stepper",
    "simulate",
    "simulate_reference",
    "with_striker",
]

"""Post-processing shared by scenes and users: power-law fits and Nesterenko's long-wave theory."""

from .nesterenko import NesterenkoChain, nesterenko
from .powerlaw import PowerLawFit, fit_power_law, fit_windows

__all__ = ["NesterenkoChain", "PowerLawFit", "fit_power_law", "fit_windows", "nesterenko"]

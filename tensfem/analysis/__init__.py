"""Post-processing shared by scenes and users: power-law fits and Nesterenko's long-wave theory."""

from .chainwave import LeadingWave, WaveSpeed, leading_wave, track_leading_wave, wave_speed
from .nesterenko import NesterenkoChain, nesterenko
from .powerlaw import PowerLawFit, fit_power_law, fit_windows

__all__ = ["LeadingWave", "NesterenkoChain", "PowerLawFit", "WaveSpeed", "fit_power_law", "fit_windows",
           "leading_wave", "nesterenko", "track_leading_wave", "wave_speed"]

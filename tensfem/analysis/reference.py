"""Numbers published in the paper (``shared/seed``), kept as reference data for comparisons and reports.

These are the paper's values, quoted with their section; tensfem's own results are never typed in anywhere.
"""

from __future__ import annotations

# Sect. 2.1: Mathematica FindFit of the t-prism F(ε) on five strain windows: (eps_lo, eps_hi, c [N], n)
PRISM_FITS: tuple[tuple[float, float, float, float], ...] = (
    (0.00, 0.05, 2199.0, 2.70),
    (0.05, 0.10, 848.0, 2.37),
    (0.10, 0.20, 269.0, 1.85),
    (0.20, 0.30, 113.0, 1.31),
    (0.30, 0.40, 63.0, 0.83),
)
PRISM_WINDOWS: tuple[float, ...] = (0.0, 0.05, 0.10, 0.20, 0.30, 0.40)

# Sect. 4: the 1D chain
CHAIN_DISC_MASS_KG = 24.82e-3
CHAIN_N_DISCS = 700
CHAIN_PRECOMPRESSION = 0.01
CHAIN_IMPACT_VELOCITY = 5.0
CHAIN_WAVE_SUPPORT_UNITS = (6.0, 7.0)

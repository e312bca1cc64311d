"""Numbers published in the paper (``shared/seed``), kept as reference data for comparisons and reports.

These are the paper's values, quoted with their section; tensfem's own results are never typed in anywhere.
"""

from __future__ import annotations

from ..builders.chain import PAPER_DISC_MASS_KG

# Sect. 2.1: Mathematica FindFit of the t-prism F(ε) on five strain windows: (eps_lo, eps_hi, c [N], n)
PRISM_FITS: tuple[tuple[float, float, float, float], ...] = (
    (0.00, 0.05, 2199.0, 2.70),
    (0.05, 0.10, 848.0, 2.37),
    (0.10, 0.20, 269.0, 1.85),
    (0.20, 0.30, 113.0, 1.31),
    (0.30, 0.40, 63.0, 0.83),
)
PRISM_WINDOWS: tuple[float, ...] = (0.0, 0.05, 0.10, 0.20, 0.30, 0.40)
# Sect. 2, eq. 2 as the paper evaluates it: Nesterenko's solitary-wave width L_n / a for (n, width)
NESTERENKO_WIDTHS: tuple[tuple[float, float], ...] = ((1.5, 4.97), (3.0, 2.22))

# Sect. 4: the 1D chain
CHAIN_DISC_MASS_KG = PAPER_DISC_MASS_KG  # typed once, as the chain builder's default
CHAIN_N_DISCS = 700
CHAIN_PRECOMPRESSION = 0.01
CHAIN_IMPACT_VELOCITY = 5.0
CHAIN_WAVE_SUPPORT_UNITS = (6.0, 7.0)

# Sect. 5.1, Table 2: 3×50 strip, single impact: v0 [m/s] -> (mean V_ccw [m/s], s_V [m/s], ε_m [%], ΔÊ_ccw [%])
STRIP_TABLE2: dict[float, tuple[float, float, float, float]] = {
    5.00: (5.67, 0.02, 33.46, 1.92),
    3.75: (5.10, 0.02, 18.41, 0.87),
    2.50: (4.27, 0.02, 8.09, 0.65),
}
# Sect. 5.1 (Fig. strip2a, v0 = 5 m/s): relative decrease of Ê_ccw between the snapshot times [s]: 2.8 % from the
# impacted base to the fixed edge, "≈ 15 %" after the reflection at the fixed base
STRIP_EHAT_DROPS: dict[tuple[float, float], float] = {(0.073, 0.151): 2.8, (0.151, 0.210): 15.0}
STRIP_EHAT_AT_0073 = 0.19  # Ê_ccw ≈ 19 % at t = 0.073 s for v0 = 5 m/s (Sect. 5.1 and 6)
# Sect. 5.2: decrease of Ê_ccw after the collision in the double-impact strips, and V_ccw around it (3×80)
STRIP_COLLISION_EHAT_DROP = {"1x80": 8.7, "3x80": 4.5, "5x80": 3.6}  # %
STRIP3x80_V_BEFORE_AFTER = (5.64, 5.62)  # m/s at t = 0.150 s and 0.187 s
# Sect. 6 (Fig. energy3d, 2×2×30 beam, v0 = 1.25 m/s): relative decrease of Ê_ccw over time windows [s] (%)
BEAM3D_EHAT_DROPS: dict[tuple[float, float], float] = {(0.086, 0.290): 22.90, (0.191, 0.290): 10.45,
                                                       (0.290, 0.400): 6.37}
BEAM3D_EHAT = 0.38  # ≈ 38 % before the fixed end (Sect. 6)

"""Nesterenko's long-wave theory for a chain with power-law contacts F = c εⁿ (paper eqs. 1–3, PHYSICS.md §8).

For masses m at spacing a, c_n = √(c a / m) [m/s]; V_s = c_n √(2/(n+1)) ε_m^((n−1)/2);
L_n = π a/(n−1) √(n(n+1)/6); c0 = c_n √n ε0^((n−1)/2). Speeds are in m/s; divide by a for chain units per second.
Sweeps over the impact speed compare with the scaling V_s ∝ v0^((n−1)/(n+1)) that follows (:func:`speed_exponent`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from ..errors import ValidationError

__all__ = ["NesterenkoChain", "exponent_from_speed_slope", "nesterenko", "speed_exponent"]


@dataclass(frozen=True)
class NesterenkoChain:
    c: float  # N
    n: float
    mass: float  # kg
    spacing: float  # m
    c_n: float  # m/s
    wave_width: float  # L_n [m]
    wave_width_units: float  # L_n / a
    solitary_speed: float  # V_s [m/s] at eps_m
    sound_speed: float  # c0 [m/s] at eps0
    eps_m: float
    eps0: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def nesterenko(c: float, n: float, mass: float, spacing: float, eps_m: float, eps0: float = 0.0) -> NesterenkoChain:
    """Evaluate eqs. 1–3 for a chain of masses ``mass`` [kg] at ``spacing`` [m] with contact law c εⁿ."""
    for name, v in (("c", c), ("mass", mass), ("spacing", spacing)):
        if not (math.isfinite(v) and v > 0):
            raise ValidationError(f"nesterenko.{name}", f"must be positive, got {v!r}")
    if not (math.isfinite(n) and n > 1):
        raise ValidationError("nesterenko.n", f"the theory needs n > 1 (stiffening), got {n!r}")
    cn = math.sqrt(c * spacing / mass)
    Ln = math.pi * spacing / (n - 1) * math.sqrt(n * (n + 1) / 6)
    Vs = cn * math.sqrt(2 / (n + 1)) * eps_m ** ((n - 1) / 2)
    c0 = cn * math.sqrt(n) * eps0 ** ((n - 1) / 2)
    return NesterenkoChain(c, n, mass, spacing, cn, Ln, Ln / spacing, Vs, c0, eps_m, eps0)


def speed_exponent(n: float) -> float:
    """β in V_s ∝ v^β: with V_s ∝ ε_m^((n−1)/2) and the particle velocity v ≈ V_s ε_m, β = (n − 1)/(n + 1)."""
    if not (math.isfinite(n) and n > 1):
        raise ValidationError("nesterenko.n", f"the theory needs n > 1 (stiffening), got {n!r}")
    return (n - 1) / (n + 1)


def exponent_from_speed_slope(beta: float) -> float:
    """The contact exponent n that a measured log–log slope β of V against impact speed implies."""
    if not (math.isfinite(beta) and 0 < beta < 1):
        raise ValidationError("nesterenko.beta", f"needs 0 < β < 1, got {beta!r}")
    return (1 + beta) / (1 - beta)

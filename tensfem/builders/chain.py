"""The 1D chain of lead discs and t-prisms (PHYSICS.md §4, paper Sect. 4).

Discs are point masses moving along x; each t-prism between two discs is a massless compression-only spring
with the prism's static F(ε) law (a :class:`~tensfem.laws.TabulatedLaw`). The last disc rests against a fixed
wall (it is fixed); a constant force F0 = F(ε0) pushes the first disc, so that the chain starts in equilibrium
at the uniform precompression ε0 with spacing a (1 − ε0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from ..laws import TabulatedLaw
from ..structure import Structure

__all__ = ["Chain", "chain", "prism_law"]


@dataclass(frozen=True)
class Chain:
    structure: Structure
    law: TabulatedLaw
    x0: NDArray[np.float64]  # (n_discs, 1) precompressed positions [m]
    external_force: NDArray[np.float64]  # (n_discs, 1): F0 on the first disc
    spacing: float  # a = unit length (rest height of a prism) [m]
    precompression: float
    precompression_force: float  # F0 [N]
    disc_mass: float


def prism_law(eps_max: float = 0.95, step: float = 0.0025, eps_cut: float = 0.45,
              regularization: str = "lock", lock_factor: float = 20.0, min_slope_factor: float = 0.1,
              lock_strain: float | None = None) -> tuple[TabulatedLaw, float]:
    """The t-prism's static F(ε) (traced by the statics) as a tabulated chain law; returns (law, h0).

    The regularisation keywords are those of :class:`~tensfem.laws.TabulatedLaw`.
    """
    from ..statics.cases import trace_prism
    from .prism import prism

    p = prism()
    c = trace_prism(p, eps_max=eps_max, step=step)
    if c.path.status != 0:
        raise ValidationError("chain.law", f"the prism curve could not be traced: {c.path.message}")
    law = TabulatedLaw(c.eps, c.force, eps_cut=eps_cut, regularization=regularization,  # type: ignore[arg-type]
                       lock_factor=lock_factor, min_slope_factor=min_slope_factor, lock_strain=lock_strain)
    return law, p.height


def chain(law: TabulatedLaw, n_discs: int = 700, disc_mass: float = 24.82e-3, spacing: float = 5.41e-3,
          precompression: float = 0.01) -> Chain:
    """Build the chain: discs 0 … n−1, prisms between neighbours, the last disc fixed (wall)."""
    if not isinstance(n_discs, (int, np.integer)) or n_discs < 3:
        raise ValidationError("chain.n_discs", f"must be an integer ≥ 3, got {n_discs!r}")
    for name, v in (("disc_mass", disc_mass), ("spacing", spacing)):
        if not (np.isfinite(v) and v > 0):
            raise ValidationError(f"chain.{name}", f"must be positive and finite, got {v!r}")
    if not (0 <= precompression < law.eps_cut):
        raise ValidationError("chain.precompression", f"must lie in [0, {law.eps_cut:g}), got {precompression!r}")
    n = int(n_discs)
    x0: NDArray[np.float64] = (np.arange(n, dtype=np.float64) * spacing * (1 - precompression))[:, None]
    members = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    fixed = np.zeros((n, 1), dtype=bool)
    fixed[-1] = True
    s = Structure(x0, members, "bar", stiffness=np.ones(n - 1), rest_length=np.full(n - 1, spacing),
                  node_mass=np.full(n, disc_mass), fixed=fixed)
    f0 = float(law(precompression))
    fe = np.zeros((n, 1))
    fe[0, 0] = f0
    return Chain(s, law, x0, fe, float(spacing), float(precompression), f0, float(disc_mass))

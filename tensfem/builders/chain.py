"""The 1D chain of lead discs and t-prisms (docs/physics.md §4, paper Sect. 4).

Discs are point masses moving along x; each t-prism between two discs is a massless compression-only spring that
carries a member law — the prism's static F(ε), a :class:`~tensfem.laws.TabulatedLaw` traced by the statics
(:func:`tensfem.studies.cases.prism_law`), or any law given. The last disc rests against a fixed wall (it is
fixed); a constant force F0 = F(ε0) pushes the first disc, so that the chain starts in equilibrium at the uniform
precompression ε0 with spacing a (1 − ε0).

Named sets: nodes ``discs``, ``first`` (the struck disc), ``wall``; members ``springs``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from ..laws import MemberLaw
from ..structure import Structure

__all__ = ["PAPER_DISC_MASS_KG", "Chain", "chain"]


@dataclass(frozen=True)
class Chain:
    structure: Structure
    law: MemberLaw
    x0: NDArray[np.float64]  # (n_discs, 1) precompressed positions [m]
    external_force: NDArray[np.float64]  # (n_discs, 1): F0 on the first disc
    spacing: float  # a = unit length (rest height of a prism) [m]
    precompression: float
    precompression_force: float  # F0 [N]
    disc_mass: float


#: the paper's lead disc (Sect. 4): the default disc mass of the chain, of its scenes and of the Nesterenko table
PAPER_DISC_MASS_KG = 24.82e-3


def chain(law: MemberLaw, n_discs: int = 700, disc_mass: float = PAPER_DISC_MASS_KG, spacing: float = 5.41e-3,
          precompression: float = 0.01) -> Chain:
    """Build the chain: discs 0 … n−1, springs with ``law`` between neighbours, the last disc fixed (wall)."""
    if not isinstance(n_discs, (int, np.integer)) or n_discs < 3:
        raise ValidationError("chain.n_discs", f"must be an integer ≥ 3, got {n_discs!r}")
    for name, v in (("disc_mass", disc_mass), ("spacing", spacing)):
        if not (np.isfinite(v) and v > 0):
            raise ValidationError(f"chain.{name}", f"must be positive and finite, got {v!r}")
    if not (0 <= precompression < 1):
        raise ValidationError("chain.precompression", f"must lie in [0, 1), got {precompression!r}")
    n = int(n_discs)
    x0: NDArray[np.float64] = (np.arange(n, dtype=np.float64) * spacing * (1 - precompression))[:, None]
    members = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    fixed = np.zeros((n, 1), dtype=bool)
    fixed[-1] = True
    s = Structure(x0, members, "bar", stiffness=np.ones(n - 1), rest_length=np.full(n - 1, spacing),
                  node_mass=np.full(n, disc_mass), fixed=fixed, laws=(law,),
                  node_sets={"discs": np.arange(n), "first": [0], "wall": [n - 1]},
                  member_sets={"springs": np.arange(n - 1)})
    stretch = np.array([-spacing * precompression])
    t0 = law.force(stretch, np.array([spacing]), np.ones(1), np.zeros(1))[0]
    f0 = float(-t0[0])  # the compressive force of a spring at ε0
    fe = np.zeros((n, 1))
    fe[0, 0] = f0
    return Chain(s, law, x0, fe, float(spacing), float(precompression), f0, float(disc_mass))

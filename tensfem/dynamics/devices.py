"""What acts on a structure besides its members: damping, gravity and a ground (docs/physics.md §13).

* :class:`Damping` – mass-proportional damping α M (every free DOF), stiffness-proportional damping β K_m acting
  through taut members only (β times each member's material tangent: zero on a slack cable), and viscous member
  dashpots c·dl/dt (zero on a slack cable). The damping forces are
  ``f_d = −α M v − Σ_e c_e (e·(v_b − v_a)) e`` over the taut members e, with ``c_e = β k_e + c_e^dashpot``.
* :func:`~tensfem.loading.gravity_force` – the weight m g of every node's lumped mass (a constant external load).
* :class:`Striker` – a rigid striker (one node of the structure, :func:`with_striker`) whose plane or spherical
  face pushes on a set of nodes with a penalty force.
* :class:`Ground` – a half-space ``(x − p)·n ≥ 0`` pushing back on every node below its surface with a penalty
  force k_c d n at penetration depth d (potential ½ k_c d²), and regularised Coulomb friction μ k_c d against the
  tangential velocity (``−μ f_n v_t / √(|v_t|² + v_reg²)``).

The explicit integrators (:mod:`.integrators`) treat the velocity-dependent forces (damping and friction) in a
*velocity stage* that holds the positions fixed: half a step of it before the symplectic step and half after
(Strang splitting, second order; the conservative part keeps its own order when there is no damping). With the
positions fixed, the only energy that changes in a velocity stage is the kinetic one, so the energy the stage
removes is exactly the drop of the kinetic energy: the energy audit books it as dissipated, and kinetic + stored
+ dissipated − the work of the loads stays constant up to the conservative scheme's own error. The mass-damping
factor is integrated exactly (v ← e^(−α τ) v), the member dashpots by Heun's second-order rule, friction by
implicit Euler with its rate frozen over the stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError
from ..loading import gravity_force
from ..structure import Structure

__all__ = ["Damping", "Ground", "Striker", "gravity_force", "with_striker"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Damping:
    """Rayleigh damping and member dashpots.

    Parameters
    ----------
    mass : α [1/s], the mass-proportional part α M (damping ratio α/(2ω) of a mode of frequency ω)
    stiffness : β [s], the stiffness-proportional part β K_m through the taut members (damping ratio β ω/2)
    members : dashpot coefficient c [N·s/m] of each member (length n_members), or one number for all; zero on
        a slack cable
    """

    mass: float = 0.0
    stiffness: float = 0.0
    members: ArrayLike | float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "stiffness"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValidationError(f"Damping.{name}", f"must be ≥ 0 and finite, got {v!r}")
        c = np.asarray(self.members, dtype=np.float64)
        if not (np.all(np.isfinite(c)) and np.all(c >= 0)):
            raise ValidationError("Damping.members", "dashpot coefficients must be ≥ 0 and finite")

    def dashpots(self, n_members: int) -> FloatArray:
        """The dashpot coefficient of each member (a ValidationError when the length is not n_members)."""
        c = np.asarray(self.members, dtype=np.float64)
        if c.ndim == 0:
            return np.full(n_members, float(c))
        if c.shape != (n_members,):
            raise ValidationError("Damping.members", f"expected one coefficient or {n_members}, got shape {c.shape}")
        return c.copy()

    @property
    def active(self) -> bool:
        return bool(self.mass > 0 or self.stiffness > 0 or np.any(np.asarray(self.members) > 0))


@dataclass(frozen=True)
class Ground:
    """A rigid half-space {x : (x − point)·normal ≥ 0} with penalty contact and regularised Coulomb friction.

    Parameters
    ----------
    point : a point of the ground surface [m]
    normal : its outward normal (normalised here)
    stiffness : penalty stiffness k_c [N/m] per node in contact (the depth at rest under a weight W is W/k_c)
    friction : Coulomb coefficient μ (0: frictionless)
    regularization : velocity v_reg [m/s] below which friction grows linearly with the sliding speed
    """

    point: ArrayLike
    normal: ArrayLike
    stiffness: float
    friction: float = 0.0
    regularization: float = 1e-3
    _n: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.point, dtype=np.float64).ravel()
        n = np.asarray(self.normal, dtype=np.float64).ravel()
        if p.shape != n.shape or not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
            raise ValidationError("Ground", "point and normal must be finite vectors of one length")
        if not np.linalg.norm(n) > 0:
            raise ValidationError("Ground.normal", "must not be zero")
        for name, lo in (("stiffness", 0.0), ("regularization", 0.0)):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > lo):
                raise ValidationError(f"Ground.{name}", f"must be positive and finite, got {v!r}")
        if not (math.isfinite(self.friction) and self.friction >= 0):
            raise ValidationError("Ground.friction", f"must be ≥ 0 and finite, got {self.friction!r}")
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "_n", n / np.linalg.norm(n))

    @property
    def unit_normal(self) -> FloatArray:
        return self._n

    def check_dim(self, dim: int) -> None:
        if np.asarray(self.point).size != dim:
            raise ValidationError("Ground.point", f"expected {dim} components (the structure is {dim}D)")

    def depth(self, x: FloatArray) -> FloatArray:
        """Penetration depth of every node [m] (zero above the surface); (x − p)·n summed axis by axis, in the
        fused kernel's order."""
        p, n = np.asarray(self.point), self._n
        h = (x[:, 0] - p[0]) * n[0]
        for a in range(1, n.size):
            h = h + (x[:, a] - p[a]) * n[a]
        return np.maximum(-h, 0.0)

    def force(self, x: FloatArray) -> FloatArray:
        """Penalty contact force on every node [N]: k_c d n."""
        return (self.stiffness * self.depth(x))[:, None] * self._n[None, :]

    def energy(self, x: FloatArray) -> float:
        """Penalty energy ½ k_c Σ d² [J]."""
        d = self.depth(x)
        return float(0.5 * self.stiffness * np.dot(d, d))

    def friction_force(self, x: FloatArray, v: FloatArray) -> FloatArray:
        """Regularised Coulomb friction −μ f_n v_t / √(|v_t|² + v_reg²) on every node in contact [N]."""
        if self.friction == 0:
            return np.zeros_like(v)
        fn = self.stiffness * self.depth(x)
        vt = v - (v @ self._n)[:, None] * self._n[None, :]
        speed = np.sqrt(np.sum(vt * vt, axis=1) + self.regularization ** 2)
        return -(self.friction * fn / speed)[:, None] * vt

    def friction_rate(self, x: FloatArray) -> FloatArray:
        """The slope μ f_n / v_reg of the friction law at rest on every node [N·s/m] (its stiffest, for the
        stable step of the velocity stage)."""
        return self.friction * self.stiffness * self.depth(x) / self.regularization


@dataclass(frozen=True)
class Striker:
    """A rigid striker: one node of the structure (its mass the striker's, no members) whose face pushes on a set
    of nodes with a penalty force (docs/physics.md §13).

    Parameters
    ----------
    node : the striker's node (:func:`with_striker` adds one)
    targets : the nodes its face can touch (indices)
    stiffness : penalty stiffness k_c [N/m] per node in contact
    normal : the face's outward normal (towards the targets), for ``face = "plane"``: a node at
        (x − x_s)·n < 0 is d = −(x − x_s)·n inside
    face : "plane" (through the striker's node) or "sphere" (of ``radius`` about it: d = R − |x − x_s|)
    radius : the sphere's radius [m]

    The force on a target is k_c d along the face's normal there, the striker feels their sum reversed, and the
    penalty energy ½ k_c Σ d² joins the contact energy of the audit.
    """

    node: int
    targets: ArrayLike
    stiffness: float
    normal: ArrayLike = (1.0, 0.0, 0.0)
    face: str = "plane"
    radius: float = 0.0
    _n: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.face not in ("plane", "sphere"):
            raise ValidationError("Striker.face", f"must be \"plane\" or \"sphere\", got {self.face!r}")
        if not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise ValidationError("Striker.stiffness", f"must be positive and finite, got {self.stiffness!r}")
        if self.face == "sphere" and not (math.isfinite(self.radius) and self.radius > 0):
            raise ValidationError("Striker.radius", f"a sphere needs a positive radius, got {self.radius!r}")
        n = np.asarray(self.normal, dtype=np.float64).ravel()
        if self.face == "plane" and not (np.all(np.isfinite(n)) and np.linalg.norm(n) > 0):
            raise ValidationError("Striker.normal", "must be a finite, non-zero vector")
        tg = np.atleast_1d(np.asarray(self.targets, dtype=np.int64))
        if tg.size == 0:
            raise ValidationError("Striker.targets", "give one node or more")
        object.__setattr__(self, "targets", tg)
        object.__setattr__(self, "_n", n / np.linalg.norm(n) if np.linalg.norm(n) > 0 else n)

    @property
    def unit_normal(self) -> FloatArray:
        """The plane face's unit normal."""
        return self._n

    def check(self, n_nodes: int, dim: int) -> None:
        tg = np.asarray(self.targets)
        if not 0 <= self.node < n_nodes or np.any((tg < 0) | (tg >= n_nodes)) or np.any(tg == self.node):
            raise ValidationError("Striker", f"node and targets must be distinct nodes 0..{n_nodes - 1}")
        if self.face == "plane" and self._n.size != dim:
            raise ValidationError("Striker.normal", f"expected {dim} components (the structure is {dim}D)")

    def _gap(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Each target's depth inside the face [m] and the face's unit normal there."""
        tg = np.asarray(self.targets)
        r = x[tg] - x[self.node]
        if self.face == "plane":
            n = self._n
            h = r[:, 0] * n[0]
            for a in range(1, n.size):
                h = h + r[:, a] * n[a]
            return np.maximum(-h, 0.0), np.broadcast_to(n, r.shape)
        sq = r[:, 0] * r[:, 0]
        for a in range(1, r.shape[1]):  # summed axis by axis, in the fused kernel's order
            sq = sq + r[:, a] * r[:, a]
        dist = np.sqrt(sq)
        safe = np.where(dist > 0, dist, 1.0)
        return np.maximum(self.radius - dist, 0.0), r / safe[:, None]

    def forces(self, x: FloatArray) -> FloatArray:
        """Contact forces on every node [N] (the targets pushed out, the striker back)."""
        d, n = self._gap(x)
        f = np.zeros_like(x)
        push = (self.stiffness * d)[:, None] * n
        np.add.at(f, np.asarray(self.targets), push)
        total = push[0].copy()
        for row in push[1:]:  # target by target, in the fused kernel's order
            total = total + row
        f[self.node] -= total
        return f

    def force(self, x: FloatArray) -> float:
        """The total contact force [N] (its magnitude, summed over the targets)."""
        return float(self.stiffness * self._gap(x)[0].sum())

    def energy(self, x: FloatArray) -> float:
        d = self._gap(x)[0]
        return float(0.5 * self.stiffness * np.dot(d, d))


def with_striker(structure: Structure, mass: float, position: ArrayLike, name: str = "striker") -> Structure:
    """The structure with one more node, free, of ``mass`` [kg] at ``position``, in the node set ``name``: a
    striker's body (:class:`Striker`)."""
    if not (math.isfinite(mass) and mass > 0):
        raise ValidationError("striker mass", f"must be positive [kg], got {mass!r}")
    p = np.asarray(position, dtype=np.float64).ravel()
    if p.size != structure.dim or not np.all(np.isfinite(p)):
        raise ValidationError("striker position", f"expected {structure.dim} finite components")
    n = structure.n_nodes
    sets = {**structure.node_sets, name: np.array([n])}
    return structure.replace(nodes=np.vstack([structure.nodes, p]), node_mass=np.append(structure.node_mass, mass),
                             fixed=np.vstack([structure.fixed, np.zeros((1, structure.dim), dtype=bool)]),
                             node_sets=sets)

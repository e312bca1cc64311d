"""Member laws: the axial force of a member as a function of its stretch s = l − l̄ (docs/physics.md §1, §4).

Every member of a :class:`~tensfem.structure.Structure` carries a law index into the structure's tuple of laws.
One law object serves the statics' :class:`~tensfem.assembly.Assembler`, the dynamics' model and the fused numba
kernel (which reads :meth:`MemberLaw.kernel_params` and :meth:`MemberLaw.kernel_table` as plain arrays):

* :class:`LinearElastic` – a bar, t = k s in tension and compression (paper eq. 9);
* :class:`Cable` – a unilateral cable, t = k s for s ≥ 0, 0 when slack (l < l̄; l = l̄ counts as taut);
* :class:`YieldingCable` – an elastic–perfectly-plastic cable: it yields at the elastic strain ``yield_strain``,
  t ≤ t_y = k l̄ ε_y, and keeps a permanent elongation p (its internal state) that only grows. The stored elastic
  energy is ½ k (s − p)² while taut, the dissipated work t_y p. The paper warns that its Nylon cables reach yield
  at 5 m/s impacts;
* :class:`BreakingCable` – a cable that breaks for good beyond its rupture strain, releasing its energy;
* :class:`BucklingBar` – a slender bar that buckles at Euler's load and follows the exact elastica after it;
* :class:`TabulatedLaw` – a compression-only law F(ε) of the compressive strain ε = −s/l̄, tabulated from a traced
  static curve (PCHIP) with an explicit regularisation beyond the table (the chain's t-prism springs).

A law maps (stretch, rest length, spring constant k = EA/l̄, internal state) to (axial force t [N], tension
positive; tangent dt/dl [N/m]; new internal state). The internal state is one number per member (the permanent
elongation of a yielding cable, 0 for every other law); a caller decides when a trial state is committed (each
converged static step, each force evaluation of an explicit run).

**The tabulated law's regularisation.** Beyond ε_cut the t-prism's static curve falls after its maximum and an
explicit run would blow up, so:

* ``"lock"``: a stiff contact lock, F = F(ε_cut) + k_lock (ε − ε_cut), with k_lock = ``lock_factor`` × the
  largest slope of the tabulated curve (the bars touching, modelled as a stiff linear contact);
* ``"linear"``: the curve continued with the slope it has at ε_cut (C¹), floored at ``min_slope_factor`` × its
  largest slope so that it keeps rising; optionally followed, beyond ``lock_strain``, by the stiff lock
  (slope ``lock_factor`` × the largest slope added): the snapped-through prism keeps a soft positive stiffness
  until it is nearly flat and its bars touch.

Why the choice matters, and how to tell (docs/physics.md §4): a steady wave of speed c in the chain of masses m and
unit length a lies on the Rayleigh line F = F(ε0) + k_R (ε − ε0), k_R = m c²/a. When the regularised branch
rises more steeply than k_R of the fastest wave the traced curve supports (the flat-topped limiting wave), a new,
faster family of waves living in the regularised range exists and a strong impact feeds it: the lock at ε_cut does
that. A continuation softer than k_R cannot carry a steady wave, and the leading wave stays on the traced curve.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .documents import Document, Value
from .errors import ValidationError

if TYPE_CHECKING:  # scipy.interpolate costs ~0.4 s to import: only tabulated laws load it
    from scipy.interpolate import PchipInterpolator

__all__ = ["LAW_TYPES", "BreakingCable", "BucklingBar", "Cable", "LawSet", "LinearElastic", "MemberLaw",
           "TabulatedLaw", "YieldingBar", "YieldingCable", "default_laws", "make_law"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Real = TypeVar("Real", float, FloatArray)  # a number or an array of them
Regularization = Literal["lock", "linear"]
N_KERNEL_PARAMS = 8  # width of a law's row in the kernel's parameter table
MODULUS_STEPS = 60  # bound on a buckling bar's Newton–bisection steps for its elastica parameter

# kernel branch of each law type (tensfem.dynamics._numba_kernels.member_force)
LINEAR, CABLE, TABULATED, YIELDING = 0, 1, 2, 3
BREAKING, BUCKLING, YIELDING_BAR = 5, 6, 7  # (the steppers mark clustered segments 4, those over friction 8)
#: the most arithmetic–geometric mean steps of :func:`ellipke`: from b₀ = √(1 − m) ≥ 3e-8 (m ≤ 1 − 1e-15) the
#: mean converges to the last bit in six; it stops where a − b ≤ AGM_TOLERANCE a
AGM_STEPS = 10
AGM_TOLERANCE = 2 * np.finfo(float).eps
# A buckled bar whose elastica parameter m is below ELASTICA_SERIES_LIMIT (its first guess, which exceeds it, is)
# takes K and E from their series instead of the mean: 2K/π = Σ R_n mⁿ and (2K − 2E)/(π m) = Σ S_n mⁿ
# (A&S 17.3.11–12: R_n = ((2n)!/(4ⁿ n!²))², S_n = 2(n + 1) R_{n+1}/(2n + 1); exact binary fractions). Five terms
# leave out R₅ m⁵ ≈ 0.06 m⁵ < 1e-16 there, and E − (1 − m)K = (π/2) m (R − S) loses nothing to cancellation: by the
# mean, the stored energy of a bar just past its critical load (m ≈ 1e-14) was off by up to 4e-6. Newton's method
# on R·(the shortening's residual), a polynomial, from a second-order guess converges to the last bits in one step
# below the limit (:func:`elastica_series_modulus`; docs/physics.md §14).
ELASTICA_SERIES_LIMIT = 1e-3
ELASTICA_R = (1.0, 0.25, 9 / 64, 25 / 256, 1225 / 16384)
ELASTICA_S = (0.5, 3 / 16, 15 / 128, 175 / 2048, 2205 / 32768)


def ellipke(m: Real) -> tuple[Real, Real]:
    """The complete elliptic integrals K(m) and E(m), 0 ≤ m < 1, by the arithmetic–geometric mean (Abramowitz &
    Stegun 17.6): a₀ = 1, b₀ = √(1 − m), c₀ = √m; a, b, c ← (a + b)/2, √(ab), (a − b)/2; K = π/(2a_N),
    E = K (1 − Σ 2ⁿ⁻¹ c_n²). Each value stops at the first step where a − b ≤ 2 ε a (a small m converges in two
    or three steps, m = 0.5 in four; a and b can end a ulp apart and swap at every later step, so the test is not
    a = b), the others going on: the fused kernel of :mod:`tensfem.dynamics` takes the same steps for each buckling
    bar with :func:`ellipke_of_a_number`, and both give the same bits. Agrees with scipy's ellipk and ellipe to a
    few ulps (tests/test_buckling.py)."""
    a = np.asarray(m, dtype=np.float64) * 0.0 + 1.0
    b = np.sqrt(1.0 - np.asarray(m, dtype=np.float64))
    c = np.sqrt(np.asarray(m, dtype=np.float64))
    w = 0.5
    total = w * (c * c)
    going = np.ones(a.shape, dtype=bool)
    for _ in range(AGM_STEPS):
        a1, b1, c1 = 0.5 * (a + b), np.sqrt(a * b), 0.5 * (a - b)
        w = 2.0 * w
        a, b, total = np.where(going, a1, a), np.where(going, b1, b), np.where(going, total + w * (c1 * c1), total)
        going = going & ~(a - b <= AGM_TOLERANCE * a)  # (b ≤ a)
        if not going.any():
            break
    K = (0.5 * np.pi) / a
    E = K * (1.0 - total)
    return (float(K), float(E)) if np.ndim(m) == 0 else (K, E)  # type: ignore[return-value]


def ellipke_of_a_number(m: float) -> tuple[float, float]:
    """:func:`ellipke` of one number, step for step (what the fused kernel compiles)."""
    a = 1.0
    b = math.sqrt(1.0 - m)
    c = math.sqrt(m)
    w = 0.5
    total = w * (c * c)
    for _ in range(AGM_STEPS):
        a, b, c = 0.5 * (a + b), math.sqrt(a * b), 0.5 * (a - b)
        w = 2.0 * w
        total = total + w * (c * c)
        if a - b <= AGM_TOLERANCE * a:
            break
    K = (0.5 * math.pi) / a
    return K, K * (1.0 - total)


def elastica_series(m: Real) -> tuple[Real, Real, Real, Real]:
    """R = 2K(m)/π, dR/dm, S = (2K − 2E)/(π m) and dS/dm by Horner's rule on :data:`ELASTICA_R` and
    :data:`ELASTICA_S` (for m below :data:`ELASTICA_SERIES_LIMIT`; a number or an array, the same operations: the
    fused kernel compiles it)."""
    cr, cs = ELASTICA_R, ELASTICA_S
    dr: Real = cr[4]  # type: ignore[assignment]  # (a number here, then of m's type)
    dq: Real = cs[4]  # type: ignore[assignment]
    r, q = cr[4] * m + cr[3], cs[4] * m + cs[3]
    dr, r = dr * m + r, r * m + cr[2]
    dq, q = dq * m + q, q * m + cs[2]
    dr, r = dr * m + r, r * m + cr[1]
    dq, q = dq * m + q, q * m + cs[1]
    dr, r = dr * m + r, r * m + cr[0]
    dq, q = dq * m + q, q * m + cs[0]
    return r, dr, q, dq  # type: ignore[return-value]


def elastica_constants(pcr: Real, rest: Real, k: Real) -> tuple[Real, Real, Real]:
    """What a buckled bar's small-m expansion needs of its critical load, rest length and stiffness: pk = P_cr/k,
    1/(l̄ + pk/2) and c = (l̄/8 + 11 pk/32)/(l̄ + pk/2) (:func:`elastica_series_modulus`), computed at every
    evaluation here and once per bar for the fused kernel, with the same operations (a number or an array)."""
    pk = pcr / k
    inv = 1.0 / (rest + 0.5 * pk)
    return pk, inv, (0.125 * rest + 0.34375 * pk) * inv


def elastica_series_modulus(short: Real, rest: Real, pk: Real, w: Real, c: Real) -> tuple[Real, Real]:
    """The elastica's parameter m and R(m) = 2K/π from w, the small-m expansion's guess (below
    :data:`ELASTICA_SERIES_LIMIT`): the shortening is pk + (l̄ + pk/2) m + (l̄/8 + 11 pk/32) m² + O(m³), pk = P_cr/k,
    so m₀ = w − c w² with c = (l̄/8 + 11 pk/32)/(l̄ + pk/2) (:func:`elastica_constants`) is off by O(w³); one Newton
    step on h(m) = R (pk R² + l̄ 2 m S/R − shortening) = pk R³ + 2 l̄ m S − shortening R, a polynomial, then leaves
    O(w⁶), and R(m) = R(m₀) − R'(m₀) (the step), off by R'' (the step)²/2 = O(w⁶) (a number or an array, the same
    operations: the fused kernel compiles it)."""
    m = w - c * (w * w)
    r, dr, q, dq = elastica_series(m)
    h = pk * (r * r * r) + 2.0 * rest * (m * q) - short * r
    dh = 3.0 * pk * (r * r) * dr + 2.0 * rest * (q + m * dq) - short * dr
    step = h / dh
    return m - step, r - dr * step


def _positive_parameter(law: object, name: str, unit: str = "") -> None:
    """Refuse a law parameter that is not a positive, finite number, naming the law and the parameter."""
    v = getattr(law, name)
    if not (np.isfinite(v) and v > 0):
        raise ValidationError(f"{type(law).__name__}.{name}", f"must be positive and finite{unit}, got {v!r}")


class MemberLaw(abc.ABC):
    """Axial force law of a member, a function of its stretch s = l − l̄ (see the module docstring).

    Subclasses set ``code`` (the fused kernel's branch) and ``type_name`` (the name scenes use), and implement
    :meth:`force` and :meth:`energy`. Arrays are per member: ``stretch``, ``rest`` (l̄ [m]), ``k`` (EA/l̄ [N/m]) and
    ``state`` (the internal variable, shape (n,)).
    """

    code: ClassVar[int]
    type_name: ClassVar[str]
    has_state: ClassVar[bool] = False
    #: numbers of internal state per member: 1, or 2 for a law whose state has a second part (a yielding bar's
    #: dissipated work); the LawSet keeps the second parts after the members' own slots
    state_width: ClassVar[int] = 1
    carries_compression: ClassVar[bool] = True
    #: the static path's event when the internal state starts to grow ("yield"; a breaking cable's "rupture")
    state_event: ClassVar[str] = "yield"
    #: a one-parameter law's parameter: the fused kernel's table holds it in column 0, and summaries name it
    parameter: ClassVar[str] = ""

    @abc.abstractmethod
    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Axial force t [N] (tension positive), tangent dt/dl [N/m] and the trial internal state."""

    @abc.abstractmethod
    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        """Stored (elastic) energy of each member [J] at the trial state."""

    def dissipated(self, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        """Work dissipated so far by each member [J] (0 for elastic laws)."""
        return np.zeros_like(rest)

    def max_tangent(self, rest: FloatArray, k: FloatArray) -> FloatArray:
        """The largest dt/dl the law can reach [N/m] (for the critical time step)."""
        return np.asarray(k, dtype=np.float64).copy()

    def kernel_params(self) -> FloatArray:
        """The law's row of the fused kernel's parameter table (length 8): its ``parameter`` first, if it has one."""
        p = np.zeros(N_KERNEL_PARAMS)
        if self.parameter:
            p[0] = getattr(self, self.parameter)
        return p

    def kernel_table(self) -> tuple[FloatArray, FloatArray]:
        """Breakpoints (n + 1,) and cubic coefficients (4, n) of a tabulated law; empty for the others."""
        return np.zeros(0), np.zeros((4, 0))

    def describe(self) -> Document:
        """Parameters for summaries (JSON-able)."""
        return {"type": self.type_name, **({self.parameter: getattr(self, self.parameter)} if self.parameter else {})}


@dataclass(frozen=True)
class LinearElastic(MemberLaw):
    """t = k s in tension and compression (a bar)."""

    code: ClassVar[int] = LINEAR
    type_name: ClassVar[str] = "linear"

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        return k * stretch, np.asarray(k, dtype=np.float64), state

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        return 0.5 * k * stretch * stretch


@dataclass(frozen=True)
class Cable(MemberLaw):
    """t = k s while taut (s ≥ 0), 0 when slack: a unilateral cable."""

    code: ClassVar[int] = CABLE
    type_name: ClassVar[str] = "cable"
    carries_compression: ClassVar[bool] = False

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        slack = stretch < 0
        return np.where(slack, 0.0, k * stretch), np.where(slack, 0.0, k), state

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        s = np.maximum(stretch, 0.0)
        return 0.5 * k * s * s


@dataclass(frozen=True)
class YieldingCable(MemberLaw):
    """Elastic–perfectly-plastic cable yielding at the elastic strain ``yield_strain`` (t_y = EA ε_y).

    The internal state is the permanent elongation p ≥ 0 [m]: the cable is slack for s < p, elastic with
    t = k (s − p) for p ≤ s ≤ p + ε_y l̄, and flows at t = t_y beyond (p grows to s − ε_y l̄; tangent 0).
    """

    yield_strain: float
    code: ClassVar[int] = YIELDING
    type_name: ClassVar[str] = "yielding_cable"
    parameter: ClassVar[str] = "yield_strain"
    has_state: ClassVar[bool] = True
    carries_compression: ClassVar[bool] = False

    def __post_init__(self) -> None:
        _positive_parameter(self, "yield_strain")

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        sy = self.yield_strain * rest
        se = stretch - state
        flowing = se > sy
        t = np.where(flowing, k * sy, np.where(se < 0, 0.0, k * se))
        tangent = np.where(flowing | (se < 0), 0.0, k)
        return t, tangent, np.where(flowing, stretch - sy, state)

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        sy = self.yield_strain * rest
        se = np.clip(stretch - state, 0.0, sy)
        return 0.5 * k * se * se

    def dissipated(self, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        return k * (self.yield_strain * rest) * state



@dataclass(frozen=True)
class YieldingBar(MemberLaw):
    """Elastic–perfectly-plastic bar yielding in tension and in compression at the elastic strain ``yield_strain``
    (t_y = EA ε_y, the same both ways; docs/physics.md §14).

    The internal state has two parts: the permanent elongation p [m], of either sign, and the work W [J] that
    plastic flow has dissipated. The bar is elastic, t = k (s − p), while abs(s − p) ≤ ε_y l̄, and flows at ±t_y
    beyond (p follows s ∓ ε_y l̄; tangent 0). Each increment of p dissipates t_y abs(Δp), which W accumulates: under
    reversed loading the dissipation is not a function of p alone, hence the second part.
    """

    yield_strain: float
    code: ClassVar[int] = YIELDING_BAR
    type_name: ClassVar[str] = "yielding_bar"
    parameter: ClassVar[str] = "yield_strain"
    has_state: ClassVar[bool] = True
    state_width: ClassVar[int] = 2

    def __post_init__(self) -> None:
        _positive_parameter(self, "yield_strain")

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, w = state[:, 0], state[:, 1]
        sy = self.yield_strain * rest
        se = stretch - p
        up, down = se > sy, se < -sy
        ty = k * sy
        t = np.where(up, ty, np.where(down, -ty, k * se))
        tangent = np.where(up | down, 0.0, k)
        p_new = np.where(up, stretch - sy, np.where(down, stretch + sy, p))
        return t, tangent, np.stack([p_new, w + ty * np.abs(p_new - p)], axis=1)

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        sy = self.yield_strain * rest
        se = np.clip(stretch - state[:, 0], -sy, sy)
        return 0.5 * k * se * se

    def dissipated(self, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        return np.asarray(state[:, 1], dtype=np.float64)



#: a breaking cable's law state while the stepper locates its break: intact, and it cannot break
HELD_INTACT = -1.0


@dataclass(frozen=True)
class BreakingCable(MemberLaw):
    """A cable that breaks for good when its strain exceeds ``rupture_strain`` (docs/physics.md §14).

    Intact, it is the unilateral cable t = k s (s ≥ 0). At the force evaluation where its stretch first exceeds
    ε_r l̄ its force drops to zero for good; its internal state becomes the elastic energy ½ k (ε_r l̄)² it holds at
    rupture, which is released (counted as dissipated). The numpy stepper locates the break inside its step (and
    the audit closes across it to the scheme's error); a static path locates it by bisection and reports it as a
    "rupture" event.
    """

    rupture_strain: float
    code: ClassVar[int] = BREAKING
    type_name: ClassVar[str] = "breaking_cable"
    parameter: ClassVar[str] = "rupture_strain"
    has_state: ClassVar[bool] = True
    carries_compression: ClassVar[bool] = False
    state_event: ClassVar[str] = "rupture"

    def __post_init__(self) -> None:
        _positive_parameter(self, "rupture_strain")

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        broken = state > 0
        breaks = (state == 0) & (stretch > self.rupture_strain * rest)  # HELD_INTACT (< 0): cannot break
        off = broken | breaks | (stretch < 0)
        sr = self.rupture_strain * rest
        return np.where(off, 0.0, k * stretch), np.where(off, 0.0, k), np.where(breaks, 0.5 * k * sr * sr, state)

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        s = np.maximum(stretch, 0.0)
        return np.where(state > 0, 0.0, 0.5 * k * s * s)

    def dissipated(self, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        return np.maximum(np.asarray(state, dtype=np.float64), 0.0)



@dataclass(frozen=True)
class BucklingBar(MemberLaw):
    """A slender pinned–pinned bar that buckles elastically at Euler's load and follows the elastica after it
    (docs/physics.md §14).

    In tension and below P_cr = π² EI/l̄² in compression, t = k s. Beyond, the compressive force P = −t and the
    shortening −s = P/k + l̄ δ solve the elastica of modulus m: P/P_cr = (2K(m)/π)², δ = 2(1 − E(m)/K(m)), with K
    and E the complete elliptic integrals (parameter m = k², k = sin(α/2), α the end rotation). It is elastic: it
    unloads along the same curve. The stored energy is P²/(2k) + (8 EI K/l̄)(E − (1 − m) K), axial plus bending.

    Parameters
    ----------
    bending_stiffness : EI [N·m²] of the bar's section
    """

    bending_stiffness: float
    code: ClassVar[int] = BUCKLING
    type_name: ClassVar[str] = "buckling_bar"
    parameter: ClassVar[str] = "bending_stiffness"

    def __post_init__(self) -> None:
        _positive_parameter(self, "bending_stiffness", " [N·m²]")

    def critical_load(self, rest: FloatArray) -> FloatArray:
        """Euler's load π² EI/l̄² of each member [N]."""
        return np.pi ** 2 * self.bending_stiffness / (np.asarray(rest, dtype=np.float64) ** 2)

    def _post_buckled(self, short: FloatArray, rest: FloatArray, k: FloatArray, pcr: FloatArray
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """P, dP/d(shortening) and the bending energy of buckled members: by the series where the first guess
        of m is below :data:`ELASTICA_SERIES_LIMIT`, by the mean elsewhere."""
        pk, inv, c = elastica_constants(pcr, rest, k)
        guess = (short - pk) * inv  # the small-m expansion's m (≥ the elastica's)
        near = guess < ELASTICA_SERIES_LIMIT
        out = np.empty((3, short.size))
        if np.any(near):
            n = np.flatnonzero(near)
            m, r = elastica_series_modulus(short[n], rest[n], pk[n], guess[n], c[n])
            out[:, n] = self._series_elastica(m, r, rest[n], k[n], pcr[n])
        if not np.all(near):
            f = np.flatnonzero(~near)
            out[:, f] = self._elastica(self._modulus(short[f], rest[f], k[f], pcr[f]), rest[f], k[f], pcr[f])
        return out[0], out[1], out[2]

    def _series_elastica(self, m: FloatArray, r_m: FloatArray, rest: FloatArray, k: FloatArray, pcr: FloatArray
                         ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`_elastica` by the series: P = P_cr R², δ = 2 m S/R, bending energy (8 EI K/l̄)(E − (1 − m) K)
        = (2π² EI/l̄) R m (R − S); P from ``r_m``, the R that :func:`elastica_series_modulus` gives with m (as the
        fused kernel takes it), the rest from the series at m."""
        r, dr, q, dq = elastica_series(m)
        P = pcr * (r_m * r_m)
        dP = pcr * 2.0 * r * dr
        dd = 2.0 * (q + m * dq) / r - 2.0 * m * q * dr / (r * r)
        tangent = 1 / (1 / k + rest * (dd / dP))
        bending = 2 * np.pi ** 2 * self.bending_stiffness / rest * (r * m * (r - q))
        return P, tangent, bending

    def _modulus(self, short: FloatArray, rest: FloatArray, k: FloatArray, pcr: FloatArray) -> FloatArray:
        """The elastica's parameter m with P_cr (2K/π)²/k + l̄ 2(1 − E/K) = the shortening: Newton's method from
        the small-m expansion to second order (:func:`elastica_series_modulus`'s m₀, or its first-order w where
        c w ≥ 1/2), safeguarded by bisection on the bracket it keeps, to the last bits (the shortening grows with
        m). Each member iterates on its own until converged and keeps the iterate at which it found itself
        converged, so that the fused kernel, member by member, takes the same steps and takes P from that
        iterate's K."""
        lo, hi = np.zeros_like(short), np.full_like(short, 1 - 1e-15)
        pk, inv, c = elastica_constants(pcr, rest, k)
        w = (short - pk) * inv
        m = np.clip(np.where(c * w < 0.5, w - c * (w * w), w), 1e-300, hi)
        active = np.ones(m.shape, dtype=bool)
        eps8 = 8 * np.finfo(float).eps
        for _ in range(MODULUS_STEPS):  # Newton takes a handful; the bisection steps halve the bracket
            kk, ee = ellipke(m)
            g = pcr * (2 * kk / np.pi) ** 2 / k + rest * 2 * (1 - ee / kk) - short
            up = g > 0
            hi, lo = np.where(active & up, m, hi), np.where(active & ~up, m, lo)
            small = m < 1e-8
            ms = np.where(small, 0.5, m)
            dk = (ee - (1 - ms) * kk) / (2 * ms * (1 - ms))
            de = (ee - kk) / (2 * ms)
            slope = np.where(small, 0.5 * pcr / k + rest,
                             pcr * 8 * kk * dk / (np.pi ** 2 * k) - rest * 2 * (de * kk - ee * dk) / kk ** 2)
            with np.errstate(divide="ignore", invalid="ignore"):
                new = m - g / slope
            new = np.where((new >= lo) & (new <= hi), new, 0.5 * (lo + hi))
            # converged where the residual is at its round-off, ε (shortening + 2 l̄), or Newton's step below ε m
            done = (np.abs(g) <= eps8 * (short + 2 * rest)) | (np.abs(new - m) <= eps8 * m)
            m = np.where(active & ~done, new, m)
            active = active & ~done
            if not active.any():
                break
        return m

    def _elastica(self, m: FloatArray, rest: FloatArray, k: FloatArray, pcr: FloatArray
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """P, dP/d(shortening) and the bending energy at parameter m."""
        kk, ee = ellipke(m)
        P = pcr * (2 * kk / np.pi) ** 2
        small = m < 1e-8  # the derivatives' limits at m → 0 (δ = 2(p − 1) + …)
        ms = np.where(small, 0.5, m)
        dk = (ee - (1 - ms) * kk) / (2 * ms * (1 - ms))
        de = (ee - kk) / (2 * ms)
        dP = pcr * 8 * kk * dk / np.pi ** 2
        dd = -2 * (de * kk - ee * dk) / kk ** 2
        ddelta_dP = np.where(small, 2 / pcr, dd / dP)
        tangent = 1 / (1 / k + rest * ddelta_dP)
        bending = 8 * self.bending_stiffness * kk / rest * (ee - (1 - m) * kk)
        return P, tangent, bending

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        pcr = self.critical_load(rest)
        buckled = -stretch * k > pcr
        t, tangent = k * stretch, np.asarray(k, dtype=np.float64) * np.ones_like(stretch)
        if np.any(buckled):
            b = np.flatnonzero(buckled)
            P, kt, _ = self._post_buckled(-stretch[b], rest[b], k[b], pcr[b])
            t = t.copy()
            t[b], tangent[b] = -P, kt
        return t, tangent, state

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        pcr = self.critical_load(rest)
        u = 0.5 * k * stretch * stretch
        buckled = -stretch * k > pcr
        if np.any(buckled):
            b = np.flatnonzero(buckled)
            P, _, bending = self._post_buckled(-stretch[b], rest[b], k[b], pcr[b])
            u = u.copy()
            u[b] = P * P / (2 * k[b]) + bending
        return u



@dataclass(frozen=True)
class TabulatedLaw(MemberLaw):
    """Compression-only tabulated law F(ε) [N] of the compressive strain ε = (l̄ − l)/l̄; t = −F(ε).

    Parameters
    ----------
    strain, force : samples of the static curve, strain increasing from 0, force(0) = 0
    eps_cut : where the tabulated curve stops and the regularisation starts (default 0.45, before the t-prism's
        force maximum near 0.5)
    regularization : "linear" (default: the chain's steady waves stay on the traced curve) or "lock" (see the
        module docstring)
    lock_factor : k_lock / max slope for "lock"
    min_slope_factor : lower bound of the continuation slope for "linear", relative to the max slope
    lock_strain : for "linear" only, where the stiff lock starts (None: never); must exceed eps_cut
    """

    strain: FloatArray
    force_samples: FloatArray
    eps_cut: float = 0.45
    regularization: Regularization = "linear"
    lock_factor: float = 20.0
    min_slope_factor: float = 0.5
    lock_strain: float | None = None
    _pchip: PchipInterpolator = field(init=False, repr=False, compare=False)
    _energy: PchipInterpolator = field(init=False, repr=False, compare=False)
    f_cut: float = field(init=False)
    slope: float = field(init=False)
    max_slope: float = field(init=False)
    lock_slope: float = field(init=False)  # extra slope beyond lock_strain (0 without one)
    code: ClassVar[int] = TABULATED
    type_name: ClassVar[str] = "tabulated"

    def __post_init__(self) -> None:
        e = np.asarray(self.strain, dtype=np.float64)
        f = np.asarray(self.force_samples, dtype=np.float64)
        self._check(e, f)
        keep = e <= self.eps_cut
        e_t, f_t = np.append(e[keep], self.eps_cut), np.append(f[keep], np.interp(self.eps_cut, e, f))
        e_t, idx = np.unique(e_t, return_index=True)
        f_t = f_t[idx]
        f_t[0] = 0.0
        if np.any(np.diff(f_t) < -1e-12 * np.abs(f_t).max()):
            raise ValidationError("TabulatedLaw.force", f"must not decrease on [0, eps_cut = {self.eps_cut:g}]")
        from scipy.interpolate import PchipInterpolator

        p = PchipInterpolator(e_t, f_t, extrapolate=False)
        slopes = p.derivative()(e_t)
        max_slope = float(np.nanmax(slopes))
        if self.regularization == "lock":
            slope = self.lock_factor * max_slope
        else:
            slope = max(float(slopes[-1]), self.min_slope_factor * max_slope)
        object.__setattr__(self, "_pchip", p)
        object.__setattr__(self, "_energy", p.antiderivative())
        object.__setattr__(self, "f_cut", float(f_t[-1]))
        object.__setattr__(self, "slope", float(slope))
        object.__setattr__(self, "max_slope", max_slope)
        object.__setattr__(self, "lock_slope",
                           self.lock_factor * max_slope if self.lock_strain is not None else 0.0)

    def _check(self, e: FloatArray, f: FloatArray) -> None:
        if e.ndim != 1 or e.shape != f.shape or e.size < 4:
            raise ValidationError("TabulatedLaw.strain", "strain and force must be 1D, equal length, ≥ 4 samples")
        if not np.all(np.isfinite(e)) or not np.all(np.isfinite(f)):
            raise ValidationError("TabulatedLaw.force", "non-finite samples")
        if np.any(np.diff(e) <= 0) or abs(e[0]) > 1e-12:
            raise ValidationError("TabulatedLaw.strain", "must start at 0 and increase strictly")
        if not (e[0] < self.eps_cut <= e[-1]):
            raise ValidationError("TabulatedLaw.eps_cut", f"must lie in (0, {e[-1]:g}], got {self.eps_cut!r}")
        self._check_regularization()

    def _check_regularization(self) -> None:
        if self.regularization not in ("lock", "linear"):
            raise ValidationError("TabulatedLaw.regularization",
                                  f"unknown regularization {self.regularization!r}; use 'lock' or 'linear'")
        if self.lock_strain is not None:
            if self.regularization != "linear":
                raise ValidationError("TabulatedLaw.lock_strain",
                                      "only the 'linear' regularization takes a lock_strain (the 'lock' locks at "
                                      "eps_cut)")
            if not (np.isfinite(self.lock_strain) and self.eps_cut < self.lock_strain < 1.0):
                raise ValidationError("TabulatedLaw.lock_strain",
                                      f"must lie in (eps_cut = {self.eps_cut:g}, 1), got {self.lock_strain!r}")
        for name in ("lock_factor", "min_slope_factor"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValidationError(f"TabulatedLaw.{name}", f"must be positive and finite, got {v!r}")

    # ---------------------------------------------------------------- F(ε) and its derivatives
    @property
    def stiffest_slope(self) -> float:
        """The largest dF/dε anywhere (for the critical time step)."""
        return max(self.max_slope, self.slope + self.lock_slope)

    def _beyond(self, e: FloatArray) -> FloatArray:
        """Force on the regularised branch (valid for e > eps_cut)."""
        f = self.f_cut + self.slope * (e - self.eps_cut)
        if self.lock_strain is not None:
            f = f + self.lock_slope * np.maximum(e - self.lock_strain, 0.0)
        return f

    def __call__(self, eps: ArrayLike) -> FloatArray:
        """Compressive force F(ε) [N] ≥ 0."""
        e = np.asarray(eps, dtype=np.float64)
        inside = np.clip(e, 0.0, self.eps_cut)
        f = np.asarray(self._pchip(inside), dtype=np.float64)
        f = np.where(e > self.eps_cut, self._beyond(e), f)
        return np.where(e > 0, f, 0.0)

    def tangent(self, eps: ArrayLike) -> FloatArray:
        """dF/dε [N]."""
        e = np.asarray(eps, dtype=np.float64)
        d = np.asarray(self._pchip.derivative()(np.clip(e, 0.0, self.eps_cut)), dtype=np.float64)
        beyond = self.slope + (self.lock_slope * (e > self.lock_strain) if self.lock_strain is not None else 0.0)
        return np.where(e > self.eps_cut, beyond, np.where(e > 0, d, 0.0))

    def strain_energy(self, eps: ArrayLike) -> FloatArray:
        """∫₀^ε F dε' [N] (multiply by l̄ for joules)."""
        e = np.asarray(eps, dtype=np.float64)
        inside = np.clip(e, 0.0, self.eps_cut)
        w = np.asarray(self._energy(inside), dtype=np.float64)
        d = np.maximum(e - self.eps_cut, 0.0)
        w = w + self.f_cut * d + 0.5 * self.slope * d * d
        if self.lock_strain is not None:
            d2 = np.maximum(e - self.lock_strain, 0.0)
            w = w + 0.5 * self.lock_slope * d2 * d2
        return np.where(e > 0, w, 0.0)

    def inverse(self, force: float) -> float:
        """ε with F(ε) = force (bisection; the law is monotone)."""
        if force <= 0:
            return 0.0
        if force > self.f_cut:
            e = self.eps_cut + (force - self.f_cut) / self.slope
            if self.lock_strain is not None and e > self.lock_strain:
                f_lock = float(self._beyond(np.array(self.lock_strain)))
                e = self.lock_strain + (force - f_lock) / (self.slope + self.lock_slope)
            return e
        lo, hi = 0.0, self.eps_cut
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if float(self(mid)) < force:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    # ---------------------------------------------------------------- the MemberLaw interface
    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        eps = -stretch / rest  # = (l̄ − l)/l̄ exactly (negation is exact)
        return -self(eps), self.tangent(eps) / rest, state

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        return self.strain_energy(-stretch / rest) * rest

    def max_tangent(self, rest: FloatArray, k: FloatArray) -> FloatArray:
        return self.stiffest_slope / np.asarray(rest, dtype=np.float64)

    @property
    def breaks(self) -> FloatArray:
        """Breakpoints of the cubic pieces on [0, eps_cut]."""
        return np.asarray(self._pchip.x, dtype=np.float64)

    @property
    def coefficients(self) -> FloatArray:
        """Cubic coefficients (4, n_pieces), highest power first (scipy's PPoly layout)."""
        return np.asarray(self._pchip.c, dtype=np.float64)

    def kernel_params(self) -> FloatArray:
        """eps_cut, f_cut, slope, lock_strain (0 without), lock_slope, pieces / breaks[-1] (then the kernel adds
        the table's offset and size)."""
        b = self.breaks
        return np.array([self.eps_cut, self.f_cut, self.slope,
                         self.lock_strain if self.lock_strain is not None else 0.0, self.lock_slope,
                         (b.size - 1) / b[-1], 0.0, 0.0])

    def kernel_table(self) -> tuple[FloatArray, FloatArray]:
        return self.breaks, self.coefficients

    def describe(self) -> Document:
        return {"type": self.type_name, "eps_cut": self.eps_cut, "regularization": self.regularization,
                "lock_factor": self.lock_factor, "min_slope_factor": self.min_slope_factor,
                "lock_strain": self.lock_strain, "samples": int(np.asarray(self.strain).size),
                "branch_slope_N": self.slope, "max_slope_N": self.max_slope}


LAW_TYPES: dict[str, type[MemberLaw]] = {c.type_name: c for c in (LinearElastic, Cable, YieldingCable, YieldingBar,
                                                                    TabulatedLaw, BucklingBar, BreakingCable)}


def make_law(type_name: str, **params: Value) -> MemberLaw:
    """A law by its scene name (``linear``, ``cable``, ``yielding_cable``, ``tabulated``) and parameters."""
    if type_name not in LAW_TYPES:
        raise ValidationError("law.type", f"unknown law {type_name!r}; use {', '.join(LAW_TYPES)}")
    try:
        return LAW_TYPES[type_name](**params)
    except TypeError as exc:
        raise ValidationError(f"law {type_name!r}", str(exc)) from None


def default_laws() -> tuple[MemberLaw, MemberLaw]:
    """The laws of member kinds 0 and 1: a linear bar and a unilateral cable."""
    return LinearElastic(), Cable()


@dataclass(frozen=True, eq=False)
class LawSet:
    """The laws of a structure's members, grouped once: evaluates every member through its own law.

    Parameters
    ----------
    laws : the structure's laws; index : (n_members,) law of each member
    """

    laws: tuple[MemberLaw, ...]
    index: IntArray
    groups: tuple[tuple[MemberLaw, IntArray | slice], ...] = field(init=False)

    def __post_init__(self) -> None:
        n = self.index.size
        groups = []
        for i, law in enumerate(self.laws):
            idx = np.flatnonzero(self.index == i)
            if idx.size:
                groups.append((law, slice(None) if idx.size == n and law.state_width == 1 else idx))
        object.__setattr__(self, "groups", tuple(groups))

    @property
    def has_state(self) -> bool:
        return any(law.has_state for law, _ in self.groups)

    @cached_property
    def second(self) -> IntArray:
        """The slot of each member's second state part (−1 for a law of one): after the n_members members' own
        slots, in member order."""
        wide = np.array([law.state_width == 2 for law in self.laws])[self.index] if self.laws else np.zeros(0, bool)
        out = np.full(self.index.size, -1, dtype=np.int64)
        out[wide] = self.index.size + np.arange(int(wide.sum()))
        return out

    @property
    def state_size(self) -> int:
        """The length of the laws' state: one slot per member, and one more per member of a two-part law."""
        return int(self.index.size + np.count_nonzero(self.second >= 0))

    def _of(self, law: MemberLaw, g: IntArray | slice, state: FloatArray) -> FloatArray:
        """The group's state: its members' slots, and for a two-part law its (n, 2) parts."""
        if law.state_width == 1:
            return state[g]
        return np.stack([state[g], state[self.second[g]]], axis=1)

    def force(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Axial forces, tangents and trial states of every member."""
        if len(self.groups) == 1 and self.groups[0][0].state_width == 1:
            return self.groups[0][0].force(stretch, rest, k, state)
        t = np.empty_like(stretch)
        kt = np.empty_like(stretch)
        new = state.copy() if self.has_state else state
        for law, g in self.groups:
            t[g], kt[g], s_new = law.force(stretch[g], rest[g], k[g], self._of(law, g, state))
            if law.state_width == 2:
                new[g], new[self.second[g]] = s_new[:, 0], s_new[:, 1]
            elif law.has_state:
                new[g] = s_new
        return t, kt, new

    def _per_group(self, method: str, n: int, *arrays: FloatArray, state: FloatArray | None = None) -> FloatArray:
        out = np.zeros(n)
        for law, g in self.groups:
            extra = () if state is None else (self._of(law, g, state),)
            out[g] = getattr(law, method)(*(a[g] for a in arrays), *extra)
        return out

    def energy(self, stretch: FloatArray, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        """Stored elastic energy of every member [J]."""
        return self._per_group("energy", stretch.size, stretch, rest, k, state=state)

    def dissipated(self, rest: FloatArray, k: FloatArray, state: FloatArray) -> FloatArray:
        """Work dissipated so far by every member [J]."""
        if not self.has_state:
            return np.zeros(rest.size)
        return self._per_group("dissipated", rest.size, rest, k, state=state)

    def max_tangent(self, rest: FloatArray, k: FloatArray) -> FloatArray:
        return self._per_group("max_tangent", rest.size, rest, k)

    def foreign_laws(self) -> list[MemberLaw]:
        """The laws (used by some member) whose exact type the fused kernel does not implement: a subclass of a
        kernel law, or any user law, is foreign even when it inherits a ``code``, since the kernel would run the
        parent's physics (issue 29)."""
        return [law for law, _ in self.groups if type(law) not in KERNEL_LAWS]

    def kernel_arrays(self) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray, FloatArray, FloatArray]:
        """Per member: law code and law row; the parameter table (n_laws, 8) with each tabulated law's offset and
        number of pieces in columns 6 and 7; the concatenated breakpoints and cubic coefficients."""
        foreign = self.foreign_laws()
        if foreign:
            raise ValidationError("backend", f"the fused kernel does not implement law {describe_type(foreign[0])}")
        codes = np.array([KERNEL_LAWS.get(type(law), -1) for law in self.laws], dtype=np.int64)
        prm = np.zeros((max(len(self.laws), 1), N_KERNEL_PARAMS))
        breaks: list[FloatArray] = []
        coefs: list[FloatArray] = []
        offset = 0
        for i, law in enumerate(self.laws):
            prm[i] = law.kernel_params()
            b, c = law.kernel_table()
            if c.shape[1]:
                if c.shape[0] != 4:
                    raise ValidationError("TabulatedLaw", "the fused kernel expects cubic (PCHIP) pieces")
                prm[i, 6], prm[i, 7] = offset, c.shape[1]
                breaks.append(b)
                coefs.append(c)
                offset += b.size
        all_b = np.concatenate(breaks) if breaks else np.zeros(1)
        all_c = np.concatenate([np.pad(c, ((0, 0), (0, 1))) for c in coefs], axis=1) if coefs else np.zeros((4, 1))
        member_code = codes[self.index] if codes.size else np.zeros(self.index.size, dtype=np.int64)
        return (np.ascontiguousarray(member_code), np.ascontiguousarray(self.index.astype(np.int64)),
                np.ascontiguousarray(prm), np.ascontiguousarray(all_b), np.ascontiguousarray(all_c))


# The laws the fused kernel implements, by exact type: the kernel dispatches on these and nothing else
KERNEL_LAWS: dict[type[MemberLaw], int] = {LinearElastic: LINEAR, Cable: CABLE, YieldingCable: YIELDING,
                                            YieldingBar: YIELDING_BAR, TabulatedLaw: TABULATED, BreakingCable: BREAKING,
                                            BucklingBar: BUCKLING}


def describe_type(law: MemberLaw) -> str:
    """``module.Class`` of a law, for messages."""
    t = type(law)
    return f"{t.__module__}.{t.__qualname__}"


def law_index_for(laws: Sequence[MemberLaw], law: ArrayLike | None, kind: NDArray[np.int8]) -> IntArray:
    """The per-member law index: given, or the member kind (bar 0 → laws[0], cable 1 → laws[1])."""
    n = kind.size
    if law is None:
        if len(laws) == 1:
            return np.zeros(n, dtype=np.int64)
        return kind.astype(np.int64)
    arr = np.array(law)
    if arr.ndim == 0:
        arr = np.full(n, arr)
    if arr.shape != (n,) or arr.dtype.kind not in "iu":
        raise ValidationError("Structure.law", f"expected {n} integer law indices, got shape {arr.shape} "
                                               f"of {arr.dtype}")
    bad = np.flatnonzero((arr < 0) | (arr >= len(laws)))
    if bad.size:
        raise ValidationError("Structure.law", f"law index {int(arr[bad[0]])} out of range for {len(laws)} laws",
                              int(bad[0]))
    return arr.astype(np.int64)


def describe_laws(laws: Sequence[MemberLaw], index: IntArray) -> list[Mapping[str, Value]]:
    """One JSON-able entry per law with the number of members that use it."""
    return [dict(law.describe(), members=int(np.sum(index == i))) for i, law in enumerate(laws)]

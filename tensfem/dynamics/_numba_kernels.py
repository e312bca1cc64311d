"""Jitted kernels of :mod:`tensfem.dynamics.steppers` (imports numba; loaded only when a fused run is asked for).

Module-level functions, so that numba's on-disk cache works (closures are recompiled in every process). The member
laws are dispatched on their code (:mod:`tensfem.laws`: 0 linear, 1 cable, 2 tabulated, 3 yielding cable,
6 buckling bar (in the member pass itself), 7 yielding bar; the stepper marks clustered segments 4, whose forces
``given_force`` computes, and the segments over pulleys with friction 8, whose lengths and forces it computes itself
and hands over) with their parameters passed as arrays; every law is evaluated with the operations, in the order,
of its numpy implementation, so the fused path reproduces the numpy path bit for bit.

A force evaluation is one pass over the members into one nodal-force array (each node's sum over its members in
index order, end 1's +w before end 0's −w: the order of numpy's ``bincount`` over the interleaved ends), then one
pass over the DOFs that forms the acceleration, clears the force, applies the kick and the drift that follows it.
The threaded kernel splits the nodes into contiguous ranges, one per thread; each thread goes through the members
touching its nodes in index order and adds to its own nodes only (owner computes), so its sums are the serial
kernel's, bit for bit.

Linear members and cables are evaluated and scattered in one pass. Tabulated springs and yielding cables get loops
of their own (``groups``: their member indices) that store their lengths and forces, and the scatter then runs over
all members in index order: a store or a call in a rarely taken branch of the elastic loop makes LLVM give up on
it (measured ×5–10 slower). For the same reason the few lines that pick a member's length and force are written
out for 2D and 3D (in ``member_forces``, and for 2D in ``part_forces``): an inlined helper returning from two
branches made the 3D and 1D loops five times slower, and the general loop runs at about two thirds of the
written-out one.

Every kernel divides as numpy does (``error_model="numpy"``): a division by zero gives inf or NaN, which the
loop's finiteness check then reports, instead of raising ZeroDivisionError from the kernel; without the zero test
before each division the 3D member pass ran 7 % faster (medians of nine interleaved rounds on the beam).

``run`` and ``run_parallel`` release the GIL while they integrate (they touch no Python object), so that runs in
several threads of one process (a Dask worker with more than one thread, a user's thread pool) integrate side by
side.
"""

import math
import types
from collections.abc import Callable

import numba
import numpy as np

from .. import laws
from ..laws import BREAKING, BUCKLING, MODULUS_STEPS, YIELDING_BAR
from . import drives

PI2 = np.pi ** 2  # as numpy's ``np.pi ** 2`` (a Python float)
EPS8 = 8 * np.finfo(float).eps

__all__ = ["run", "run_parallel"]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def tabulated(e, prm, r, breaks, pc):  # pragma: no cover - jitted
    """F(ε) of :class:`~tensfem.laws.TabulatedLaw`, evaluated as scipy evaluates the PCHIP (the interval
    found exactly, then c3 + c2 s + c1 s² + c0 s³ summed in that order): bit-identical to the numpy path."""
    # row r of prm: eps_cut, f_cut, slope, lock_strain (0 without), lock_slope (0 without), pieces /
    # breaks[-1], offset of the table in breaks/pc, number of pieces. Both branches are evaluated and then
    # selected: branch-free, it runs twice as fast as if/elif here.
    ec = min(max(e, 0.0), prm[r, 0])  # numpy's clip(e, 0, eps_cut)
    off = int(prm[r, 6])
    last = int(prm[r, 7]) - 1
    # the piece with breaks[i] <= ec < breaks[i + 1] (the last one at the end): guessed as if the breaks were
    # evenly spaced (the traced curve nearly is), then walked to the exact one
    i = min(int(ec * prm[r, 5]), last)
    while i < last and breaks[off + i + 1] <= ec:
        i += 1
    while i > 0 and breaks[off + i] > ec:
        i -= 1
    s = ec - breaks[off + i]
    s2 = s * s  # scipy's z = 1, s, s², s³ built by repeated multiplication, terms summed low order first
    q = off + i
    inside = ((0.0 + pc[3, q]) + pc[2, q] * s) + pc[1, q] * s2 + pc[0, q] * (s2 * s)
    beyond = prm[r, 1] + prm[r, 2] * (e - prm[r, 0]) + prm[r, 4] * max(e - prm[r, 3], 0.0)  # + 0.0 without a lock
    f = beyond if e > prm[r, 0] else inside
    return f if e > 0.0 else 0.0


#: K(m) and E(m) by the arithmetic–geometric mean: :func:`tensfem.laws.ellipke_of_a_number`, compiled (the steps
#: :func:`tensfem.laws.ellipke` takes for each value of an array)
_ellipke_of_a_number: Callable[[float], tuple[float, float]] = laws.ellipke_of_a_number
ellipke = numba.njit(cache=True, fastmath=False, error_model="numpy")(_ellipke_of_a_number)
# the quadrature of the drives' work across a table's knots: drives.table_kink_work, compiled (the same bits)
table_kink_work = numba.njit(cache=True, fastmath=False, error_model="numpy")(drives.table_kink_work)


# the series of K and E below ``laws.ELASTICA_SERIES_LIMIT``, compiled (:func:`tensfem.laws.elastica_series`)
_elastica_series: Callable[[float], tuple[float, float, float, float]] = laws.elastica_series
elastica_series = numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")(_elastica_series)


# a buckled bar's series branch: tensfem.laws' function, compiled (the same bits), a copy that calls the compiled
# series
elastica_series_modulus = numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")(
    types.FunctionType(laws.elastica_series_modulus.__code__, {**vars(laws), "elastica_series": elastica_series},
                       "elastica_series_modulus"))


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def buckling(m, s, rest, k, bc):  # pragma: no cover - jitted
    """The axial force of :class:`~tensfem.laws.BucklingBar` m at stretch s: k s up to Euler's load, then
    :func:`buckled`'s. Inlined in the member pass, the buckled branch a call. ``bc[m]`` holds the bar's P_cr and
    :func:`~tensfem.laws.elastica_constants`, the stepper's (with numpy's operations; the kernel actuates linear
    members and cables only, so they stay those of the structure): four divisions that took about half the buckled
    law's time, and the only one of a bar below Euler's load."""
    if not -s * k[m] > bc[m, 0]:
        return k[m] * s
    return buckled(-s, rest[m], k[m], bc[m, 0], bc[m, 1], bc[m, 2], bc[m, 3])


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def buckled(short, rest, k, pcr, pk, inv, c):  # pragma: no cover - jitted
    """−P of the elastica whose parameter solves the shortening ``short`` of a bar past its critical load
    ``pcr``, with the numpy path's steps (``BucklingBar._post_buckled``): the series below
    ``laws.ELASTICA_SERIES_LIMIT``, else Newton–bisection member by member (``BucklingBar._modulus`` and
    ``_elastica``)."""
    guess = (short - pk) * inv
    if guess < laws.ELASTICA_SERIES_LIMIT:
        _, r = elastica_series_modulus(short, rest, pk, guess, c)
        return -(pcr * (r * r))
    lo, hi = 0.0, 1 - 1e-15
    m = min(max(guess - c * (guess * guess) if c * guess < 0.5 else guess, 1e-300), hi)
    converged = False
    kk = 0.0
    for _ in range(MODULUS_STEPS):
        kk, ee = ellipke(m)
        r = 2 * kk / np.pi
        g = pcr * (r * r) / k + rest * 2 * (1 - ee / kk) - short
        if g > 0:
            hi = m
        else:
            lo = m
        if m < 1e-8:
            slope = 0.5 * pcr / k + rest
        else:
            dk = (ee - (1 - m) * kk) / (2 * m * (1 - m))
            de = (ee - kk) / (2 * m)
            slope = pcr * 8 * kk * dk / (PI2 * k) - rest * 2 * (de * kk - ee * dk) / (kk * kk)
        new = m - g / slope
        if not (new >= lo and new <= hi):
            new = 0.5 * (lo + hi)
        if abs(g) <= EPS8 * (short + 2 * rest) or abs(new - m) <= EPS8 * m:
            converged = True
            break  # m converged: P from its K
        m = new
    if not converged:
        kk, _ = ellipke(m)
    r = 2 * kk / np.pi
    return -(pcr * (r * r))


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def member_length(x, i, j):  # pragma: no cover - jitted
    """|x_j − x_i|, the squared components summed axis by axis (the numpy path's order)."""
    ll = 0.0
    for d in range(x.shape[1]):
        dd = x[j, d] - x[i, d]
        ll += dd * dd
    return np.sqrt(ll)


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def law_forces(x, members, code, tab, yl, k, rest, lid, prm, breaks, pc, plastic, t,
               ll):  # pragma: no cover - jitted
    """Lengths and axial forces of the tabulated springs (``tab``), the stateful members (``yl``, in member order:
    yielding cables, breaking cables and yielding bars, told apart by their ``code``); the state (a yielding
    member's permanent elongation and a yielding bar's dissipated work, a breaking cable's released energy) is
    updated in place (committed at every force evaluation), with the numpy laws' operations. (The buckling bars'
    forces are the member pass's own: :func:`buckling`.)"""
    for q in range(tab.shape[0]):
        m = tab[q]
        ll[m] = member_length(x, members[m, 0], members[m, 1])
        t[m] = -tabulated(-(ll[m] - rest[m]) / rest[m], prm, lid[m], breaks, pc)
    second = members.shape[0]  # the next two-part law's second slot (LawSet.second: in member order)
    for q in range(yl.shape[0]):
        m = yl[q]
        ll[m] = member_length(x, members[m, 0], members[m, 1])
        s = ll[m] - rest[m]
        if code[m] == YIELDING_BAR:  # permanent elongation here, dissipated work in its second slot
            sy = prm[lid[m], 0] * rest[m]
            p = plastic[m]
            se = s - p
            ty = k[m] * sy
            if se > sy:
                t[m] = ty
                pn = s - sy
            elif se < -sy:
                t[m] = -ty
                pn = s + sy
            else:
                t[m] = k[m] * se
                pn = p
            plastic[m] = pn
            plastic[second] = plastic[second] + ty * abs(pn - p)
            second += 1
            continue
        if code[m] == BREAKING:  # intact (0), held intact (< 0) or broken (> 0)
            breaks = plastic[m] == 0.0 and s > prm[lid[m], 0] * rest[m]
            if breaks:
                sr = prm[lid[m], 0] * rest[m]
                plastic[m] = 0.5 * k[m] * sr * sr
            t[m] = 0.0 if (plastic[m] > 0.0 or s < 0.0) else k[m] * s
            continue
        sy = prm[lid[m], 0] * rest[m]
        se = s - plastic[m]
        if se > sy:
            plastic[m] = s - sy
            t[m] = k[m] * sy
        else:
            t[m] = 0.0 if se < 0.0 else k[m] * se


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def cluster_sums(x, members, rest, cl_members, cl_ptr, cl_share, cl_dynamic, cl_sums, ll):  # pragma: no cover
    """The lengths of the clustered cables' segments into ``ll``, and each cluster's elongation Σ (l_s − l̄_s) into
    ``cl_sums`` (docs/physics.md §15): cluster c holds the members ``cl_members[cl_ptr[c]:cl_ptr[c + 1]]`` in path
    order, summed in that order from zero as numpy's ``bincount`` sums them (:meth:`tensfem.clusters.ClusterMap.pool`).
    Where an actuator moves a cluster (``cl_dynamic``), each segment's share l̄_s/l̄_c of the rest lengths of now
    into ``cl_share`` (otherwise the stepper's, computed once with numpy's operations). Each segment's force, its
    share of the elongation through its law, is :func:`given_force`'s, in the member pass. The lengths are written
    out for 2D and 3D, as in ``member_forces`` (the general loop's length took a third more time on the strip)."""
    dim = x.shape[1]
    for c in range(cl_ptr.shape[0] - 1):
        stretch = 0.0
        for q in range(cl_ptr[c], cl_ptr[c + 1]):
            m = cl_members[q]
            i = members[m, 0]
            j = members[m, 1]
            if dim == 2:
                d0 = x[j, 0] - x[i, 0]
                d1 = x[j, 1] - x[i, 1]
                lm = np.sqrt(d0 * d0 + d1 * d1)
            elif dim == 3:
                d0 = x[j, 0] - x[i, 0]
                d1 = x[j, 1] - x[i, 1]
                d2 = x[j, 2] - x[i, 2]
                lm = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            else:
                lm = member_length(x, i, j)
            ll[m] = lm
            stretch += lm - rest[m]
        cl_sums[c] = stretch
        if cl_dynamic:
            total = 0.0
            for q in range(cl_ptr[c], cl_ptr[c + 1]):
                total += rest[cl_members[q]]
            for q in range(cl_ptr[c], cl_ptr[c + 1]):
                m = cl_members[q]
                cl_share[m] = rest[m] / total


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def given_force(m, ll, t, k, cl_share, cl_cable, cl_owner, cl_sums):  # pragma: no cover - jitted
    """The length and axial force of a member whose force the member pass does not compute itself: a clustered
    segment's share l̄_s/l̄_c (``cl_share``, by member) of its cluster's elongation (``cl_sums``) through its law,
    a cable's k s where s ≥ 0 (``cl_cable``), else k s; any other's (a law's special pass, a pulley's) as stored in
    ``ll`` and ``t``. The cable's zero is a factor, as in :func:`member_forces` (a branch there made the clustered
    strip's member pass several times slower)."""
    c = cl_owner[m]
    if c < 0:
        return ll[m], t[m]
    sm = cl_share[m] * cl_sums[c]
    return ll[m], (k[m] * sm) * ((~cl_cable[c]) | (sm >= 0.0))


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def cluster_pool(x, members, rest, cl_members, cl_ptr, cl_cable, se, pl):  # pragma: no cover - jitted
    """Each clustered segment's share of its cluster's stretch (zero where a cable cluster is slack) into ``se``
    and of its cluster's length into ``pl``, with the shares l̄_s/l̄_c of the rest lengths of now: the numpy path's
    ``ClusterMap.pool`` of the stretches and the lengths (``TrussModel.drive_rate``)."""
    for c in range(cl_ptr.shape[0] - 1):
        stretch = 0.0
        length = 0.0
        total = 0.0
        for q in range(cl_ptr[c], cl_ptr[c + 1]):
            m = cl_members[q]
            lm = member_length(x, members[m, 0], members[m, 1])
            stretch += lm - rest[m]
            length += lm
            total += rest[m]
        for q in range(cl_ptr[c], cl_ptr[c + 1]):
            m = cl_members[q]
            share = rest[m] / total
            sm = share * stretch
            se[m] = 0.0 if (cl_cable[c] and sm < 0.0) else sm
            pl[m] = share * length


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def kick(x, v, a, f, f_ext, inv_m, free, ck, fresh, cd, drift):  # pragma: no cover - jitted
    """One pass over the DOFs: with ``fresh``, a = M⁻¹ (f_ext − f) on free DOFs (0 on fixed ones) and f cleared;
    then v += ck a; then, with ``drift``, the next drift x += cd v. Each DOF sees the numpy path's operations in
    its order; fusing the passes saves reading and writing the node arrays up to three more times.

    The arrays are C-contiguous (the stepper's copies) and run through flat, one loop per combination of the flags:
    a flat loop with no flag test inside ran 2.4–3 × faster than the (node, axis) double loop with the tests
    inside, on the beam's 5028 DOFs. (A helper function for the loop body, called per DOF, ran 80 × slower:
    numba counts the references of its array arguments at every call.)"""
    X = x.reshape(-1)  # one view per statement: see kick_parallel
    V = v.reshape(-1)
    A = a.reshape(-1)
    F = f.reshape(-1)
    FE = f_ext.reshape(-1)
    IM = inv_m.reshape(-1)
    FR = free.reshape(-1)
    if fresh and drift:
        for q in range(X.shape[0]):
            aq = IM[q] * (FE[q] - F[q]) if FR[q] else 0.0
            A[q] = aq
            F[q] = 0.0
            vq = V[q] + ck * aq
            V[q] = vq
            X[q] += cd * vq
    elif fresh:
        for q in range(X.shape[0]):
            aq = IM[q] * (FE[q] - F[q]) if FR[q] else 0.0
            A[q] = aq
            F[q] = 0.0
            V[q] += ck * aq
    elif drift:
        for q in range(X.shape[0]):
            vq = V[q] + ck * A[q]
            V[q] = vq
            X[q] += cd * vq
    else:
        for q in range(X.shape[0]):
            V[q] += ck * A[q]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def drift_flat(x, v, c):  # pragma: no cover - jitted
    """x += c v over the flat (C-contiguous) arrays."""
    X = x.reshape(-1)
    V = v.reshape(-1)
    for q in range(X.shape[0]):
        X[q] += c * V[q]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def member_forces(x, f, t, ll, members, code, k, rest, special, tab, yl, lid, prm, breaks, pc, bc, cl_members,
                  cl_ptr, cl_share, cl_cable, cl_owner, cl_sums, cl_dynamic, plastic):  # pragma: no cover - jitted
    """f += the internal nodal forces (f is zero on entry: the pass that consumes it clears it).

    A cable's force is k s times the 0/1 of "a bar, or not slack" rather than a branch: as a wave passes, cables go
    slack and taut in no predictable order; without the branch the strip and beam loops ran 1.15–1.2 × faster
    mid-run (benchmarks/loop.py times its reference loop both ways). The value is the numpy path's (k s where
    taut; a zero, possibly −0.0, where slack: the same forces), and a NaN stretch still gives a NaN force."""
    if special:
        law_forces(x, members, code, tab, yl, k, rest, lid, prm, breaks, pc, plastic, t, ll)
    if cl_ptr.shape[0] > 1:  # clustered segments: code CLUSTERED, their lengths and forces stored here
        cluster_sums(x, members, rest, cl_members, cl_ptr, cl_share, cl_dynamic, cl_sums, ll)
    dim = x.shape[1]
    if dim == 2:  # the lattice case, written out (same operation order as the general loop)
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            if code[m] <= 1:
                lm = np.sqrt(d0 * d0 + d1 * d1)
                s = lm - rest[m]
                tm = (k[m] * s) * ((code[m] == 0) | (s >= 0.0))  # a slack cable: 0 (see member_forces)
            elif code[m] == BUCKLING:  # (no pass of its own: its cost is the law's arithmetic)
                lm = np.sqrt(d0 * d0 + d1 * d1)
                tm = buckling(m, lm - rest[m], rest, k, bc)
            else:
                lm, tm = given_force(m, ll, t, k, cl_share, cl_cable, cl_owner, cl_sums)
            w0 = tm * (d0 / lm)
            w1 = tm * (d1 / lm)
            f[j, 0] += w0
            f[i, 0] -= w0
            f[j, 1] += w1
            f[i, 1] -= w1
    elif dim == 3:  # the beams, written out likewise (the general loop below runs at two thirds of this speed)
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            d2 = x[j, 2] - x[i, 2]
            if code[m] <= 1:
                lm = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                s = lm - rest[m]
                tm = (k[m] * s) * ((code[m] == 0) | (s >= 0.0))  # a slack cable: 0 (see member_forces)
            elif code[m] == BUCKLING:
                lm = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                tm = buckling(m, lm - rest[m], rest, k, bc)
            else:
                lm, tm = given_force(m, ll, t, k, cl_share, cl_cable, cl_owner, cl_sums)
            w0 = tm * (d0 / lm)
            w1 = tm * (d1 / lm)
            w2 = tm * (d2 / lm)
            f[j, 0] += w0
            f[i, 0] -= w0
            f[j, 1] += w1
            f[i, 1] -= w1
            f[j, 2] += w2
            f[i, 2] -= w2
    else:
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            if code[m] <= 1:
                lm = member_length(x, i, j)
                s = lm - rest[m]
                tm = (k[m] * s) * ((code[m] == 0) | (s >= 0.0))  # a slack cable: 0 (see member_forces)
            elif code[m] == BUCKLING:
                lm = member_length(x, i, j)
                tm = buckling(m, lm - rest[m], rest, k, bc)
            else:
                lm, tm = given_force(m, ll, t, k, cl_share, cl_cable, cl_owner, cl_sums)
            for d in range(dim):
                w = tm * ((x[j, d] - x[i, d]) / lm)
                f[j, d] += w
                f[i, d] -= w


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def track_peak(x, members, rest, peak):  # pragma: no cover - jitted
    """peak = max(peak, l²) for every member at the current positions, l² summed axis by axis (the numpy path's
    operations). The largest squared length gives the largest strain (√ and the strain's subtraction and division
    round monotonically, so the strain of the largest l² is the largest strain, bit for bit), without a square
    root or a division per member and step; the select compiles without a branch."""
    dim = x.shape[1]
    for m in range(members.shape[0]):
        i = members[m, 0]
        j = members[m, 1]
        ll = 0.0
        for d in range(dim):
            dd = x[j, d] - x[i, d]
            ll += dd * dd
        p = peak[m]
        peak[m] = ll if ll > p else p


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def ground_depth(x, i, gp, gn):  # pragma: no cover - jitted
    """Node i's depth max(−(x − p)·n, 0) below the ground, (x − p)·n summed axis by axis, NaN kept (the numpy
    path's ``Ground.depth``)."""
    h = (x[i, 0] - gp[0]) * gn[0]
    for a in range(1, x.shape[1]):
        h = h + (x[i, a] - gp[a]) * gn[a]
    d = -h
    return d if (d > 0.0) | (d != d) else 0.0


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def ground_forces(x, f, gp, gn, gk):  # pragma: no cover - jitted
    """f −= k_c d n on every node, d its depth below the ground (after the member pass, as the numpy path subtracts
    the ground's force from the members')."""
    dim = x.shape[1]
    for i in range(x.shape[0]):
        kd = gk * ground_depth(x, i, gp, gn)
        for a in range(dim):
            f[i, a] = f[i, a] - kd * gn[a]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def striker_forces(x, f, node, targets, k, normal, sphere, radius):  # pragma: no cover - jitted
    """The numpy path's ``f − Striker.forces(x)``: each target pushed out by k d along the face's normal there
    (f −= push), the striker back by their sum (f += Σ push, summed target by target)."""
    dim = x.shape[1]
    total = np.zeros(dim)
    for q in range(targets.shape[0]):
        i = targets[q]
        if sphere:
            sq = (x[i, 0] - x[node, 0]) * (x[i, 0] - x[node, 0])
            for a in range(1, dim):
                sq = sq + (x[i, a] - x[node, a]) * (x[i, a] - x[node, a])
            dist = np.sqrt(sq)
            d = radius - dist
            safe = dist if dist > 0 else 1.0
        else:
            h = (x[i, 0] - x[node, 0]) * normal[0]
            for a in range(1, dim):
                h = h + (x[i, a] - x[node, a]) * normal[a]
            d = -h
            safe = 1.0
        d = d if (d > 0.0) | (d != d) else 0.0
        kd = k * d
        for a in range(dim):
            na = (x[i, a] - x[node, a]) / safe if sphere else normal[a]
            push = kd * na
            f[i, a] = f[i, a] - push
            total[a] = push if q == 0 else total[a] + push
    for a in range(dim):
        f[node, a] = f[node, a] - (0.0 - total[a])


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def damp_2d(v, f, i, j, cm, e0, e1):  # pragma: no cover - jitted
    """f += c (e·Δv) e of one 2D member (e·Δv summed axis by axis; end j's +w before end i's −w)."""
    t = cm * ((v[j, 0] - v[i, 0]) * e0 + (v[j, 1] - v[i, 1]) * e1)
    w0 = t * e0
    w1 = t * e1
    f[j, 0] += w0
    f[i, 0] -= w0
    f[j, 1] += w1
    f[i, 1] -= w1


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def damp_3d(v, f, i, j, cm, e0, e1, e2):  # pragma: no cover - jitted
    """f += c (e·Δv) e of one 3D member (as ``damp_2d``)."""
    t = cm * (((v[j, 0] - v[i, 0]) * e0 + (v[j, 1] - v[i, 1]) * e1) + (v[j, 2] - v[i, 2]) * e2)
    w0 = t * e0
    w1 = t * e1
    w2 = t * e2
    f[j, 0] += w0
    f[i, 0] -= w0
    f[j, 1] += w1
    f[i, 1] -= w1
    f[j, 2] += w2
    f[i, 2] -= w2


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def damping_coefficient(m, s, code, k, dash, beta):  # pragma: no cover - jitted
    """Member m's viscous coefficient β k + c^dashpot at stretch s, zero on a slack cable (or a member of no
    stiffness)."""
    slack = (k[m] == 0.0) | ((code[m] == 1) & (s < 0.0))
    return 0.0 if slack else beta * k[m] + dash[m]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def damping_geometry(x, v, f, members, code, k, rest, dash, beta, e, c):  # pragma: no cover - jitted
    """Each member's unit direction e (x_j − x_i)/l and viscous coefficient c (``damping_coefficient``), stored
    for the velocity stage (the positions do not move in it), and in the same pass f += c (e·Δv) e at the
    velocities v: the stage's first ``member_damping``, with its operations. Written out for 2D and 3D, as
    ``member_forces`` is: the general loop took 1.7 × as long on the strip (a throwaway timing of this pass)."""
    dim = x.shape[1]
    if dim == 2:
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            lm = np.sqrt(d0 * d0 + d1 * d1)
            cm = damping_coefficient(m, lm - rest[m], code, k, dash, beta)
            e0 = d0 / lm
            e1 = d1 / lm
            c[m] = cm
            e[m, 0] = e0
            e[m, 1] = e1
            damp_2d(v, f, i, j, cm, e0, e1)
    elif dim == 3:
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            d2 = x[j, 2] - x[i, 2]
            lm = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            cm = damping_coefficient(m, lm - rest[m], code, k, dash, beta)
            e0 = d0 / lm
            e1 = d1 / lm
            e2 = d2 / lm
            c[m] = cm
            e[m, 0] = e0
            e[m, 1] = e1
            e[m, 2] = e2
            damp_3d(v, f, i, j, cm, e0, e1, e2)
    else:
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            lm = member_length(x, i, j)
            c[m] = damping_coefficient(m, lm - rest[m], code, k, dash, beta)
            for a in range(dim):
                e[m, a] = (x[j, a] - x[i, a]) / lm
        member_damping(v, f, members, e, c)


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def member_damping(v, f, members, e, c):  # pragma: no cover - jitted
    """f += Σ_e c_e (e·Δv) e over the members: the numpy path's ``nodal_force(c · rate, direction)`` (f is zero
    on entry; e·Δv summed axis by axis). Written out for 2D and 3D, as ``member_forces`` is."""
    dim = v.shape[1]
    if dim == 2:
        for m in range(members.shape[0]):
            damp_2d(v, f, members[m, 0], members[m, 1], c[m], e[m, 0], e[m, 1])
    elif dim == 3:
        for m in range(members.shape[0]):
            damp_3d(v, f, members[m, 0], members[m, 1], c[m], e[m, 0], e[m, 1], e[m, 2])
    else:
        for m in range(members.shape[0]):
            i = members[m, 0]
            j = members[m, 1]
            t = c[m] * ((v[j, 0] - v[i, 0]) * e[m, 0])
            f[j, 0] += t * e[m, 0]
            f[i, 0] -= t * e[m, 0]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def damping_acceleration(f, inv_m, free, out):  # pragma: no cover - jitted
    """out = M⁻¹ (−f) on free DOFs (0 on fixed ones), f cleared."""
    F = f.reshape(-1)
    IM = inv_m.reshape(-1)
    FR = free.reshape(-1)
    O = out.reshape(-1)
    for q in range(O.shape[0]):
        O[q] = IM[q] * (-F[q]) if FR[q] else 0.0
        F[q] = 0.0


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def friction_stage(x, v, free, node_mass, tau, gp, gn, gk, mu, reg):  # pragma: no cover - jitted
    """The numpy path's ``TrussModel._stage_friction``: each node's tangential velocity divided by
    1 + τ μ f_n / (m √(|v_t|² + v_reg²)), f_n = k_c d."""
    dim = x.shape[1]
    for i in range(x.shape[0]):
        fn = gk * ground_depth(x, i, gp, gn)
        vn = v[i, 0] * gn[0]
        for a in range(1, dim):
            vn = vn + v[i, a] * gn[a]
        ss = 0.0
        for a in range(dim):
            vt = v[i, a] - vn * gn[a]
            ss = vt * vt if a == 0 else ss + vt * vt
        speed = np.sqrt(ss + reg * reg)
        m = node_mass[i] if node_mass[i] > 0 else 1.0
        factor = 1.0 / (1.0 + tau * mu * fn / (m * speed))
        for a in range(dim):
            vt = v[i, a] - vn * gn[a]
            v[i, a] = vn * gn[a] + factor * vt if free[i, a] else 0.0


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def velocity_stage(x, v, f, members, code, k, rest, inv_m, free, first, tau, has_mass, mass_factor, visc, dash,
                   beta, dof_mass, damped, ke, a0, a1, vt, ve, vc, geometry, friction, gp, gn, gk, mu,
                   reg):  # pragma: no cover - jitted
    """The numpy path's ``TrussModel.velocity_stage`` over a time ``tau``: friction, the member dashpots and β K_m
    by Heun's rule, the mass damping exactly (v ← e^(−α τ) v, the factor given), in that order before the
    symplectic step (``first``) and the reverse after it; each DOF's kinetic-energy drop added to ``damped``.
    ``geometry``: compute the members' directions and coefficients (False: those in ``ve``, ``vc`` are of these
    positions already, from the stage that ended the previous step)."""
    V = v.reshape(-1)
    DM = dof_mass.reshape(-1)
    KE = ke.reshape(-1)
    D = damped.reshape(-1)
    n = V.shape[0]
    for q in range(n):
        KE[q] = 0.5 * DM[q] * V[q] * V[q]
    for step in range(3):
        part = 2 - step if first else step  # 0 mass, 1 members, 2 friction: reversed before the step
        if part == 2:
            if friction:
                friction_stage(x, v, free, dof_mass[:, 0], tau, gp, gn, gk, mu, reg)
        elif part == 1:
            if visc:
                A0 = a0.reshape(-1)
                A1 = a1.reshape(-1)
                VT = vt.reshape(-1)
                if geometry:
                    damping_geometry(x, v, f, members, code, k, rest, dash, beta, ve, vc)
                else:
                    member_damping(v, f, members, ve, vc)
                damping_acceleration(f, inv_m, free, a0)
                for q in range(n):
                    VT[q] = V[q] + tau * A0[q]
                member_damping(vt, f, members, ve, vc)
                damping_acceleration(f, inv_m, free, a1)
                for q in range(n):
                    V[q] = V[q] + (0.5 * tau) * (A0[q] + A1[q])
        elif has_mass:
            for q in range(n):
                V[q] = V[q] * mass_factor
    for q in range(n):
        D[q] = D[q] + (KE[q] - 0.5 * DM[q] * V[q] * V[q])


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def stage_at(t_stage, act, am, aptr, akind, aprm, atptr, at, av, rest0, ea, x, v, f, members, code, k, rest, inv_m,
             free, first, tau, has_mass, mass_factor, visc, dash, beta, dof_mass, damped, ke, a0, a1, vt, ve, vc,
             geometry, friction, gp, gn, gk, mu, reg):  # pragma: no cover - jitted
    """``velocity_stage`` at time ``t_stage``: where it computes the members' damping geometry of actuated
    members, with their rest lengths of that time (the numpy path's model clock)."""
    if act and visc and geometry:
        actuate(rest, k, rest0, ea, am, aptr, akind, aprm, atptr, at, av, t_stage)
    velocity_stage(x, v, f, members, code, k, rest, inv_m, free, first, tau, has_mass, mass_factor, visc, dash, beta,
                   dof_mass, damped, ke, a0, a1, vt, ve, vc, geometry, friction, gp, gn, gk, mu, reg)


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def contact_forces(x, f, ground, gp, gn, gk, sk_node, sk_ptr, sk_targets, sk_k, sk_normal, sk_sphere,
                   sk_radius):  # pragma: no cover - jitted
    """The ground's and the strikers' penalty forces, after the members' (the numpy path's order)."""
    if ground:
        ground_forces(x, f, gp, gn, gk)
    for j in range(sk_node.shape[0]):
        striker_forces(x, f, sk_node[j], sk_targets[sk_ptr[j]:sk_ptr[j + 1]], sk_k[j], sk_normal[j], sk_sphere[j],
                       sk_radius[j])


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def twice_value(kind, prm, tt, vv, t, rate):  # pragma: no cover - jitted
    """``Twice.__call__`` (or ``rate``) with its operations: see ``factor_value``."""
    if t <= 0:
        return 0.0
    if kind == 3:
        w = 2 * math.pi * prm[1]
        if rate:
            return prm[3] * t + prm[0] / w * (math.cos(prm[2]) - math.cos(w * t + prm[2]))
        return (0.5 * prm[3] * t * t + prm[0] / w * t * math.cos(prm[2])
                - prm[0] / (w * w) * (math.sin(w * t + prm[2]) - math.sin(prm[2])))
    n = tt.shape[0]
    k = max(np.searchsorted(tt, t, side="right") - 1, 0)
    slope = (vv[k + 1] - vv[k]) / (tt[k + 1] - tt[k]) if k + 1 < n else 0.0
    tau = t - tt[k]
    phi, v, d = vv[k], vv[n + k], vv[2 * n + k]
    if rate:
        return v + phi * tau + 0.5 * slope * tau * tau
    return d + v * tau + 0.5 * phi * tau * tau + slope * tau * tau * tau / 6


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def factor_value(kind, prm, tt, vv, t, rate):  # pragma: no cover - jitted
    """φ(t), or φ'(t) with ``rate``, of :mod:`tensfem.dynamics.drives`' Table (kind 0: its times ``tt`` and values
    ``vv``) or Sine (kind 1: amplitude, frequency, phase, offset in ``prm``), or of a ``Twice`` (kind 2 of a table:
    its knots ``tt`` and φ, ∫φ, ∫∫φ there in ``vv``; kind 3 of a sine), with the Python operations."""
    if kind >= 2:
        return twice_value(kind, prm, tt, vv, t, rate)
    if kind == 1:
        if rate:
            w = 2 * math.pi * prm[1]
            return prm[0] * w * math.cos(w * t + prm[2])
        return prm[3] + prm[0] * math.sin(2 * math.pi * prm[1] * t + prm[2])
    n = tt.shape[0]
    if rate:
        if n == 1 or t < tt[0] or t >= tt[n - 1]:
            return 0.0
    else:
        if n == 1 or t <= tt[0]:
            return vv[0]
        if t >= tt[n - 1]:
            return vv[n - 1]
    i = np.searchsorted(tt, t, side="right") - 1  # (a walk from the first knot cost a long record's length each time)
    i = min(max(i, 0), n - 2)
    if rate:
        return (vv[i + 1] - vv[i]) / (tt[i + 1] - tt[i])
    return vv[i] + (t - tt[i]) * (vv[i + 1] - vv[i]) / (tt[i + 1] - tt[i])


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def timed_load(f_ext, out, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, t):  # pragma: no cover - jitted
    """out = f_ext + Σ_j φ_j(t) F_j, load by load (the numpy path's ``TrussModel.f_ext_at``)."""
    O = out.reshape(-1)
    FE = f_ext.reshape(-1)
    for q in range(O.shape[0]):
        O[q] = FE[q]
    for j in range(tl_kind.shape[0]):
        phi = factor_value(tl_kind[j], tl_prm[j], tl_t[tl_ptr[j]:tl_ptr[j + 1]], tl_v[tl_ptr[j]:tl_ptr[j + 1]], t,
                           False)
        F = tl_force[j].reshape(-1)
        for q in range(O.shape[0]):
            O[q] = O[q] + phi * F[q]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def timed_rate(x, x_ref, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, t, conj):  # pragma: no cover - jitted
    """∂E/∂t of the timed loads: −Σ_j φ_j'(t) F_j·(x − x_ref), each dot product summed in order (the numpy path's
    ``np.add.accumulate``); each load's G_j = −F_j·(x − x_ref) into ``conj[j]``."""
    X = x.reshape(-1)
    XR = x_ref.reshape(-1)
    rate = 0.0
    for j in range(tl_kind.shape[0]):
        F = tl_force[j].reshape(-1)
        acc = 0.0
        for q in range(X.shape[0]):
            term = F[q] * (X[q] - XR[q])
            acc = term if q == 0 else acc + term
        rate -= factor_value(tl_kind[j], tl_prm[j], tl_t[tl_ptr[j]:tl_ptr[j + 1]], tl_v[tl_ptr[j]:tl_ptr[j + 1]], t,
                             True) * acc
        conj[j] = -acc
    return rate


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def actuate(rest, k, rest0, ea, am, aptr, akind, aprm, atptr, at, av, t):  # pragma: no cover - jitted
    """The actuated members' rest lengths l̄⁰ φ(t) and stiffnesses EA/l̄ at time t, actuator by actuator (the numpy
    path's ``TrussModel.rest_at`` and ``Assembler.member_state``)."""
    for j in range(akind.shape[0]):
        phi = factor_value(akind[j], aprm[j], at[atptr[j]:atptr[j + 1]], av[atptr[j]:atptr[j + 1]], t, False)
        for q in range(aptr[j], aptr[j + 1]):
            m = am[q]
            rest[m] = rest0[m] * phi
            k[m] = ea[m] / rest[m]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def actuator_rate(rate, x, members, code, rest0, ea, am, aptr, akind, aprm, atptr, at, av, t, se, pl,
                  conj):  # pragma: no cover - jitted
    """``rate`` plus the actuators' power Σ (∂U/∂l̄) l̄⁰ φ'(t), ∂U/∂l̄ = U/l̄ − t_axial l/l̄, each actuator's sum in its
    members' order (the numpy path's ``TrussModel.drive_rate``; linear members and cables). A clustered segment
    (code 4) takes its cluster's stretch and length shares from ``se`` and ``pl`` (``cluster_pool``). Each actuator's
    G = Σ (∂U/∂l̄) l̄⁰ goes into the last entries of ``conj``."""
    first = conj.shape[0] - akind.shape[0]
    for j in range(akind.shape[0]):
        tt, vv = at[atptr[j]:atptr[j + 1]], av[atptr[j]:atptr[j + 1]]
        phi = factor_value(akind[j], aprm[j], tt, vv, t, False)
        acc = 0.0
        for q in range(aptr[j], aptr[j + 1]):
            m = am[q]
            r = rest0[m] * phi
            km = ea[m] / r
            if code[m] == 4:
                lm = pl[m]
                u = 0.5 * km * se[m] * se[m]
                force = km * se[m]
            else:
                lm = member_length(x, members[m, 0], members[m, 1])
                sm = lm - r
                taut = code[m] == 0 or sm >= 0.0
                sem = sm if taut else 0.0
                u = 0.5 * km * sem * sem
                force = km * sm if taut else 0.0
            term = (u / r - force * lm / r) * rest0[m]
            acc = term if q == aptr[j] else acc + term
        conj[first + j] = acc
        rate = rate + acc * factor_value(akind[j], aprm[j], tt, vv, t, True)
    return rate


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def place(mov, x, v, X0, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, t):  # pragma: no cover - jitted
    """The moved DOFs where their motions put them at time t, x = X + φ(t) d and v = φ'(t) d, motion by motion
    (the numpy path's ``TrussModel.place``); nothing without motions (``mov`` False)."""
    if not mov:
        return
    X = x.reshape(-1)
    V = v.reshape(-1)
    XR = X0.reshape(-1)
    for j in range(mo_kind.shape[0]):
        tt, vv = mo_t[mo_tptr[j]:mo_tptr[j + 1]], mo_v[mo_tptr[j]:mo_tptr[j + 1]]
        phi = factor_value(mo_kind[j], mo_prm[j], tt, vv, t, False)
        dphi = factor_value(mo_kind[j], mo_prm[j], tt, vv, t, True)
        D = mo_d[j].reshape(-1)
        for q in range(X.shape[0]):
            if D[q] != 0.0:
                X[q] = XR[q] + phi * D[q]
                V[q] = dphi * D[q]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def motion_rate(rate, mf, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, t, conj, first):  # pragma: no cover - jitted
    """``rate`` plus the drivers' power Σ_j φ_j'(t) f_int·d_j, ``mf`` the members' nodal forces f_int, each dot
    product summed in order (the numpy path's ``TrussModel.drive_rate``); each motion's G_j = f_int·d_j into
    ``conj[first + j]``."""
    F = mf.reshape(-1)
    for j in range(mo_kind.shape[0]):
        D = mo_d[j].reshape(-1)
        acc = 0.0
        for q in range(F.shape[0]):
            term = F[q] * D[q]
            acc = term if q == 0 else acc + term
        conj[first + j] = acc
        rate = rate + factor_value(mo_kind[j], mo_prm[j], mo_t[mo_tptr[j]:mo_tptr[j + 1]],
                                   mo_v[mo_tptr[j]:mo_tptr[j + 1]], t, True) * acc
    return rate


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def at_time(timed, f_ext, fe_t, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, act, rest, k, rest0, ea, am, aptr,
            akind, aprm, atptr, at, av, t):  # pragma: no cover - jitted
    """The time-dependent parts of a force evaluation at time t: the load histories' total load, the actuated
    members' rest lengths and stiffnesses."""
    if timed:
        timed_load(f_ext, fe_t, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, t)
    if act:
        actuate(rest, k, rest0, ea, am, aptr, akind, aprm, atptr, at, av, t)


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def kink_work(driven, t0, t1, g0, g1, tl_kind, tl_ptr, tl_t, tl_v, mo_kind, mo_tptr, mo_t, mo_v, akind, atptr, at,
              av):  # pragma: no cover - jitted
    """``driven`` plus what the trapezoidal rule missed across each table drive's knots in the step [t0, t1]
    (``table_kink_work``), drive by drive in ``drive_rate``'s order: the numpy path's ``TrussModel.kink_work``."""
    d = 0
    for j in range(tl_kind.shape[0]):
        if tl_kind[j] == 0:
            driven = driven + table_kink_work(tl_t[tl_ptr[j]:tl_ptr[j + 1]], tl_v[tl_ptr[j]:tl_ptr[j + 1]], t0, t1,
                                              g0[d], g1[d])
        d += 1
    for j in range(mo_kind.shape[0]):
        if mo_kind[j] == 0:
            driven = driven + table_kink_work(mo_t[mo_tptr[j]:mo_tptr[j + 1]], mo_v[mo_tptr[j]:mo_tptr[j + 1]], t0,
                                              t1, g0[d], g1[d])
        d += 1
    for j in range(akind.shape[0]):
        if akind[j] == 0:
            driven = driven + table_kink_work(at[atptr[j]:atptr[j + 1]], av[atptr[j]:atptr[j + 1]], t0, t1, g0[d],
                                              g1[d])
        d += 1
    return driven


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def drive_rate(x, x_ref, timed, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, act, members, code, rest0, ea, am,
               aptr, akind, aprm, atptr, at, av, mov, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, mf, t, ll, k, rest,
               special, tab, yl, lid, prm, breaks, pc, bc, cl_members, cl_ptr, cl_share, cl_cable, cl_owner, cl_sums,
               cl_dynamic, plastic, tcur, conj):  # pragma: no cover - jitted
    """∂E/∂t at time ``tcur``: the load histories', the motions' drivers' and the actuators' power, in the numpy
    path's order, and each drive's G into ``conj`` (``TrussModel.drive_terms``). The motions' f_int is a member
    pass into ``mf``, with the actuated rest lengths of time ``tcur`` and on a copy of the law state: like the numpy
    path's trial state, the pass commits none."""
    g = timed_rate(x, x_ref, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, tcur, conj) if timed else 0.0
    if act and (mov or cl_ptr.shape[0] > 1):  # the passes below read the actuated rest lengths of time tcur
        actuate(rest, k, rest0, ea, am, aptr, akind, aprm, atptr, at, av, tcur)  # (the next evaluation sets its own)
    if mov:
        mf[:] = 0.0
        trial = plastic.copy() if special else plastic
        member_forces(x, mf, t, ll, members, code, k, rest, special, tab, yl, lid, prm, breaks, pc, bc, cl_members,
                      cl_ptr, cl_share, cl_cable, cl_owner, cl_sums, cl_dynamic, trial)
        g = motion_rate(g, mf, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, tcur, conj, tl_kind.shape[0])
    if act:
        if cl_ptr.shape[0] > 1:  # t and ll are scratch here: the clusters' shares of stretch and length
            cluster_pool(x, members, rest, cl_members, cl_ptr, cl_cable, t, ll)
        g = actuator_rate(g, x, members, code, rest0, ea, am, aptr, akind, aprm, atptr, at, av, tcur, t, ll, conj)
    return g


@numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)  # see the module's docstring on the GIL
def run(x, v, a, a_valid, n_steps, h, kinds, coefs, f, t, ll, members, code, k, rest, special, tab, yl, lid, prm,
        breaks, pc, bc, cl_members, cl_ptr, cl_share, cl_cable, cl_owner, cl_sums, cl_dynamic, plastic, track, peak,
        f_ext, inv_m, free, stage, has_mass, mass_factor, visc, dash, beta, dof_mass, damped, ke, a0, a1, vt, ve, vc,
        ground, gp, gn, gk, friction, mu, reg, sk_node, sk_ptr, sk_targets, sk_k, sk_normal, sk_sphere, sk_radius,
        timed, t0, x_ref, fe_t, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, driven, act, am, aptr, akind, aprm,
        atptr, at, av, rest0, ea, mov, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, X0, mf, conj0, conj1,
        work):  # pragma: no cover - jitted
    n_eval = 0
    valid = a_valid
    n_ops = kinds.shape[0]
    tau = 0.5 * h
    geo = False  # the members' damping geometry in ve, vc is of the current positions
    tcur = t0  # the state's time, advanced step by step as the numpy path does
    fe = fe_t if timed else f_ext
    # ∂E/∂t of the drives (0 without any; ``work`` False: the stepper integrates it itself, over pulleys)
    g0 = 0.0
    if work:
        g0 = drive_rate(x, x_ref, timed, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, act, members, code, rest0,
                        ea, am, aptr, akind, aprm, atptr, at, av, mov, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v,
                        mf, t, ll, k, rest, special, tab, yl, lid, prm, breaks, pc, bc, cl_members, cl_ptr, cl_share,
                        cl_cable, cl_owner, cl_sums, cl_dynamic, plastic, tcur, conj0)
    for _ in range(n_steps):
        ts = tcur  # the time of the coming kick: the drifts so far advance it
        if stage & 1:  # half a velocity stage before the symplectic step (docs/physics.md §13); the stage that ended
            # the previous step left the members' geometry at these positions (and this time)
            stage_at(tcur, act, am, aptr, akind, aprm, atptr, at, av, rest0, ea, x, v, f, members, code, k, rest,
                     inv_m, free, True, tau, has_mass, mass_factor, visc, dash, beta, dof_mass, damped, ke, a0, a1, vt,
                     ve, vc, not geo, friction, gp, gn, gk, mu, reg)
        o = 0
        while o < n_ops:
            c = coefs[o] * h
            if kinds[o] == 0:  # drift
                drift_flat(x, v, c)
                ts += c
                place(mov, x, v, X0, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, ts)
                valid = False
                o += 1
                continue
            fresh = not valid  # kick, with the drift after it (within the step) in the same pass
            if fresh:
                at_time(timed, f_ext, fe_t, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, act, rest, k, rest0, ea,
                        am, aptr, akind, aprm, atptr, at, av, ts)
                member_forces(x, f, t, ll, members, code, k, rest, special, tab, yl, lid, prm, breaks, pc,
                              bc, cl_members, cl_ptr, cl_share, cl_cable, cl_owner, cl_sums, cl_dynamic, plastic)
                contact_forces(x, f, ground, gp, gn, gk, sk_node, sk_ptr, sk_targets, sk_k, sk_normal, sk_sphere,
                               sk_radius)
                n_eval += 1
                valid = True
            drift = o + 1 < n_ops and kinds[o + 1] == 0
            kick(x, v, a, f, fe, inv_m, free, c, fresh, coefs[o + 1] * h if drift else 0.0, drift)
            if drift:
                ts += coefs[o + 1] * h
                place(mov, x, v, X0, mo_d, mo_kind, mo_prm, mo_tptr, mo_t, mo_v, ts)
                valid = False
                o += 2
            else:
                o += 1
        if stage & 2:  # and half a velocity stage after it, at the step's end (``stage``: 1 the first, 2 this; 4:
            # this call started at the step's end, the closing call of a step over pulleys with friction)
            t_end = tcur if stage & 4 else tcur + h  # (an inline if among the arguments defeats numba's bytecode)
            stage_at(t_end, act, am, aptr, akind, aprm, atptr, at, av, rest0, ea, x, v, f,
                     members, code, k, rest, inv_m, free, False, tau, has_mass, mass_factor, visc, dash, beta,
                     dof_mass, damped, ke, a0, a1, vt, ve, vc, True, friction, gp, gn, gk, mu, reg)
            geo = True
        tstart = tcur
        tcur += h
        if work:  # ∂E/∂t over the step by the trapezoidal rule, split at a table's knots (the numpy path's
            # operations; it stays 0 without drives)
            g1 = drive_rate(x, x_ref, timed, tl_force, tl_kind, tl_prm, tl_ptr, tl_t, tl_v, act, members, code,
                            rest0, ea, am, aptr, akind, aprm, atptr, at, av, mov, mo_d, mo_kind, mo_prm, mo_tptr,
                            mo_t, mo_v, mf, t, ll, k, rest, special, tab, yl, lid, prm, breaks, pc, bc, cl_members,
                            cl_ptr, cl_share, cl_cable, cl_owner, cl_sums, cl_dynamic, plastic, tcur, conj1)
            driven = kink_work(driven + 0.5 * h * (g0 + g1), tstart, tcur, conj0, conj1, tl_kind, tl_ptr, tl_t,
                               tl_v, mo_kind, mo_tptr, mo_t, mo_v, akind, atptr, at, av)
            g0 = g1
            conj0[:] = conj1
        if track:  # strains from the structure's own rest lengths, as the numpy path measures them
            track_peak(x, members, rest0, peak)
    return n_eval, valid, driven


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def part_forces(x, f, t, ll, members, code, k, rest, bc, mlist, lo, hi, spare):  # pragma: no cover - jitted
    """The members ``mlist`` (in index order) add their forces to the ends in [lo, hi): ``member_forces``' loop,
    written out for 2D and 3D in the same way, with the end it does not own sent to this part's ``spare`` row of f
    (never read). Picking the row is a select, not a branch around the stores: with the branches, the threaded 2D
    force pass ran slower on two threads than the serial one (12.2 against 9.0 ms on the 60×1700 strip); with the
    spare rows it runs 1.5 × faster (7.3 against 11.0 ms; medians of five rounds each)."""
    dim = x.shape[1]
    for q in range(mlist.shape[0]):
        m = mlist[q]
        i = members[m, 0]
        j = members[m, 1]
        jj = j if (j >= lo) & (j < hi) else spare
        ii = i if (i >= lo) & (i < hi) else spare
        if dim == 2:
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            if code[m] <= 1:
                lm = np.sqrt(d0 * d0 + d1 * d1)
                s = lm - rest[m]
                tm = (k[m] * s) * ((code[m] == 0) | (s >= 0.0))  # a slack cable: 0 (see member_forces)
            elif code[m] == BUCKLING:
                lm = np.sqrt(d0 * d0 + d1 * d1)
                tm = buckling(m, lm - rest[m], rest, k, bc)
            else:
                lm, tm = ll[m], t[m]
            w0 = tm * (d0 / lm)
            w1 = tm * (d1 / lm)
            f[jj, 0] += w0
            f[ii, 0] -= w0
            f[jj, 1] += w1
            f[ii, 1] -= w1
        else:
            if code[m] <= 1:
                lm = member_length(x, i, j)
                s = lm - rest[m]
                tm = (k[m] * s) * ((code[m] == 0) | (s >= 0.0))  # a slack cable: 0 (see member_forces)
            elif code[m] == BUCKLING:
                lm = member_length(x, i, j)
                tm = buckling(m, lm - rest[m], rest, k, bc)
            else:
                lm, tm = ll[m], t[m]
            for d in range(dim):
                w = tm * ((x[j, d] - x[i, d]) / lm)
                f[jj, d] += w
                f[ii, d] -= w


@numba.njit(parallel=True, cache=True, fastmath=False, error_model="numpy")
def member_forces_parts(x, f, t, ll, members, code, k, rest, special, tab, yl, lid, prm, breaks, pc, bc, plastic,
                        bounds, mptr, mlist):  # pragma: no cover - jitted
    """``member_forces`` in parallel, owner computes: part p owns the nodes [bounds[p], bounds[p+1]) and goes
    through the members touching them (``mlist[mptr[p]:mptr[p+1]]``, in index order), adding each member's force
    to the ends it owns only. Every node's sum thus runs over its members in index order, as in the serial
    kernel (the same bits); a member across two parts is evaluated by both. f has one spare row per part after
    the nodes' rows (see ``part_forces``), cleared here."""
    if special:
        law_forces(x, members, code, tab, yl, k, rest, lid, prm, breaks, pc, plastic, t, ll)
    n = x.shape[0]
    f[n:] = 0.0
    for p in numba.prange(bounds.shape[0] - 1):
        part_forces(x, f, t, ll, members, code, k, rest, bc, mlist[mptr[p]:mptr[p + 1]], bounds[p], bounds[p + 1],
                    n + p)


@numba.njit(parallel=True, cache=True, fastmath=False, error_model="numpy")
def kick_parallel(x, v, a, f, f_ext, inv_m, free, ck, fresh, cd, drift):  # pragma: no cover - jitted
    """``kick`` over the DOFs in parallel (each DOF's operations as in the serial kernel, flat as there).

    One flat view per statement: with the views made in one tuple assignment (``X, V = x.reshape(-1), …``),
    numba 0.68's parallel mode wrote to copies and the updates were lost (compare numba/numba#8772, reshape in
    parallel mode; test_fused_numba_matches_numpy_bit_for_bit caught it). Written out beside ``kick`` rather than
    compiled from one Python function twice, with and without parallel=True: both would share one entry of numba's
    cache, which keys on the function, not on its target options (numba/numba#6845)."""
    X = x.reshape(-1)
    V = v.reshape(-1)
    A = a.reshape(-1)
    F = f.reshape(-1)
    FE = f_ext.reshape(-1)
    IM = inv_m.reshape(-1)
    FR = free.reshape(-1)
    if fresh and drift:
        for q in numba.prange(X.shape[0]):
            aq = IM[q] * (FE[q] - F[q]) if FR[q] else 0.0
            A[q] = aq
            F[q] = 0.0
            vq = V[q] + ck * aq
            V[q] = vq
            X[q] += cd * vq
    elif fresh:
        for q in numba.prange(X.shape[0]):
            aq = IM[q] * (FE[q] - F[q]) if FR[q] else 0.0
            A[q] = aq
            F[q] = 0.0
            V[q] += ck * aq
    elif drift:
        for q in numba.prange(X.shape[0]):
            vq = V[q] + ck * A[q]
            V[q] = vq
            X[q] += cd * vq
    else:
        for q in numba.prange(X.shape[0]):
            V[q] += ck * A[q]


@numba.njit(parallel=True, cache=True, fastmath=False, error_model="numpy")
def drift_parallel(x, v, c):  # pragma: no cover - jitted
    """``drift_flat`` in parallel."""
    X = x.reshape(-1)
    V = v.reshape(-1)
    for q in numba.prange(X.shape[0]):
        X[q] += c * V[q]


@numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)  # serial: its passes are the parallel ones
def run_parallel(x, v, a, a_valid, n_steps, h, kinds, coefs, f, t, ll, members, code, k, rest, special, tab, yl, lid,
                 prm, breaks, pc, bc, cl_members, cl_ptr, cl_share, cl_cable, cl_owner, cl_sums, cl_dynamic, plastic,
                 track, peak, f_ext, inv_m, free, bounds, mptr, mlist):  # pragma: no cover - jitted
    # (no clusters here: make_stepper runs a model with clusters on the serial kernel)
    n_eval = 0
    valid = a_valid
    n_ops = kinds.shape[0]
    for _ in range(n_steps):
        o = 0
        while o < n_ops:
            c = coefs[o] * h
            if kinds[o] == 0:
                drift_parallel(x, v, c)
                valid = False
                o += 1
                continue
            fresh = not valid
            if fresh:
                member_forces_parts(x, f, t, ll, members, code, k, rest, special, tab, yl, lid, prm, breaks, pc,
                                    bc, plastic, bounds, mptr, mlist)
                n_eval += 1
                valid = True
            drift = o + 1 < n_ops and kinds[o + 1] == 0
            kick_parallel(x, v, a, f, f_ext, inv_m, free, c, fresh, coefs[o + 1] * h if drift else 0.0, drift)
            if drift:
                valid = False
                o += 2
            else:
                o += 1
        if track:
            track_peak(x, members, rest, peak)
    return n_eval, valid

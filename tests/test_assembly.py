import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given

import tensfem as tf
from tensfem import members as mk

from .strategies import structures


def taylor_slope(asm, x, delta, geometric=True):
    """Fitted slope of log|f(x+εδ) − f(x) − ε K δ| against log ε (2 for a correct tangent)."""
    f0 = asm.internal_force(x).ravel()
    K = asm.tangent_stiffness(x, geometric=geometric)
    Kd = K @ delta.ravel()
    eps = np.logspace(-2, -4, 5)
    rem = np.array([np.linalg.norm(asm.internal_force(x + e * delta).ravel() - f0 - e * Kd) for e in eps])
    scale = np.linalg.norm(Kd) + np.linalg.norm(f0)
    if np.all(rem <= 1e-11 * scale):  # linear response (e.g. 1D, or all members slack): remainder is round-off
        return 2.0, rem
    return np.polyfit(np.log(eps), np.log(rem), 1)[0], rem


@given(structures())
def test_taylor_tangent_random(data):
    s, rng = data
    asm = tf.Assembler(s)
    x = s.nodes.copy()
    delta = rng.normal(size=x.shape) * 0.05
    slope, rem = taylor_slope(asm, x, delta)
    assert slope == pytest.approx(2.0, abs=0.15), rem


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("cable_state", ["taut", "mixed"])
def test_taylor_fails_without_geometric_term(dim, cable_state, rng):
    """The Taylor test detects a missing geometric stiffness: slope drops to 1 in 2D/3D with stressed members."""
    X = rng.uniform(-1, 1, size=(5, dim))
    C = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 0], [0, 2]])
    L = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
    kinds = ["bar", "cable", "cable", "bar", "cable", "cable"]
    rest = L / 1.5 if cable_state == "taut" else np.where(np.arange(6) % 2, L * 1.5, L / 1.5)
    s = tf.Structure(X, C, kinds, axial_stiffness=np.full(6, 3.0), rest_length=rest)
    asm = tf.Assembler(s)
    delta = rng.normal(size=X.shape) * 0.05
    good, _ = taylor_slope(asm, X, delta)
    bad, _ = taylor_slope(asm, X, delta, geometric=False)
    assert good == pytest.approx(2.0, abs=0.15)
    assert bad == pytest.approx(1.0, abs=0.15)


@given(structures())
def test_tangent_symmetric(data):
    s, rng = data
    asm = tf.Assembler(s)
    x = s.nodes + rng.normal(size=s.nodes.shape) * 0.01
    K = asm.tangent_stiffness(x)
    assert abs(K - K.T).max() <= 1e-12 * max(abs(K).max(), 1e-300)
    Kr = asm.tangent_stiffness(x, reduced=True)
    assert Kr.shape == (asm.free_dofs.size,) * 2
    # the dense build (small systems' statics) holds the same values, bit for bit, full and reduced
    assert np.array_equal(asm.tangent_stiffness_dense(x), K.toarray())
    assert np.array_equal(asm.tangent_stiffness_dense(x, reduced=True), Kr.toarray())


def test_tangent_matches_dense_assembly(rng):
    """Sparse scatter through the precomputed pattern equals a naive dense loop over members."""
    X = rng.uniform(-1, 1, size=(6, 3))
    C = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [0, 3], [1, 4]])
    s = tf.Structure(X, C, "bar", axial_stiffness=rng.uniform(1, 2, 8), prestrain=rng.uniform(-0.1, 0.1, 8))
    asm = tf.Assembler(s)
    st = asm.member_state(X)
    blocks = mk.tangent_blocks(st.length, st.direction, st.force, st.k_eff)
    Kd = np.zeros((18, 18))
    for m, (a, b) in enumerate(C):
        for p, q, sgn in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            Kd[3 * p:3 * p + 3, 3 * q:3 * q + 3] += sgn * blocks[m]
    assert np.allclose(asm.tangent_stiffness(X).toarray(), Kd, rtol=1e-14, atol=1e-14)
    v = rng.normal(size=X.shape)
    assert np.allclose(asm.tangent_matvec(X, v).ravel(), Kd @ v.ravel(), rtol=1e-12, atol=1e-12)


def rotation(dim, rng):
    if dim == 1:
        return np.array([[-1.0]])
    A = np.linalg.qr(rng.normal(size=(dim, dim)))[0]
    if np.linalg.det(A) < 0:
        A[:, 0] *= -1
    return A


@given(structures())
def test_rigid_motion_leaves_member_forces(data):
    s, rng = data
    asm = tf.Assembler(s)
    x = s.nodes + rng.normal(size=s.nodes.shape) * 0.01
    t0 = asm.member_state(x).force
    Q = rotation(s.dim, rng)
    y = x @ Q.T + rng.normal(size=s.dim)
    assert np.allclose(asm.member_state(y).force, t0, rtol=1e-10, atol=1e-12)
    # and forces rotate with the body
    assert np.allclose(asm.internal_force(y), asm.internal_force(x) @ Q.T, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("dim,n_rigid", [(1, 1), (2, 3), (3, 6)])
def test_free_body_zero_modes(dim, n_rigid, rng):
    """A stress-free, kinematically determinate free body has exactly the rigid-body zero modes."""
    if dim == 1:
        X = np.array([[0.0], [1.0], [2.5]])
        C = [[0, 1], [1, 2]]
    elif dim == 2:
        X = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
        C = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]]
    else:
        X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
        C = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    s = tf.Structure(X, C, "bar", axial_stiffness=1.0)
    K = tf.Assembler(s).tangent_stiffness(X).toarray()
    w = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(w) < 1e-10 * w.max()) == n_rigid
    assert w.min() > -1e-10 * w.max()


def test_slack_cables_contribute_nothing(rng):
    X = rng.uniform(-1, 1, size=(4, 3))
    C = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    L = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
    s = tf.Structure(X, C, "cable", axial_stiffness=1.0, rest_length=L * 1.1)
    asm = tf.Assembler(s)
    assert np.all(asm.internal_force(X) == 0.0)
    assert asm.tangent_stiffness(X).count_nonzero() == 0
    assert np.all(asm.member_energy(X) == 0.0)
    # the same members as bars do carry compression
    sb = s.replace(kind=np.zeros(4, dtype=np.int8))
    assert np.all(tf.Assembler(sb).member_state(X).force < 0)


def test_energy_gradient_is_internal_force(rng):
    """f_int is the gradient of the elastic energy (central differences)."""
    X = rng.uniform(-1, 1, size=(5, 2))
    C = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 0], [1, 3]])
    L = np.linalg.norm(X[C[:, 1]] - X[C[:, 0]], axis=1)
    s = tf.Structure(X, C, ["bar", "cable"] * 3, axial_stiffness=2.0, rest_length=L / 1.3)
    asm = tf.Assembler(s)
    f = asm.internal_force(X).ravel()
    h = 1e-6
    g = np.zeros_like(f)
    for i in range(f.size):
        e = np.zeros(f.size)
        e[i] = h
        g[i] = (asm.elastic_energy(X + e.reshape(X.shape)) - asm.elastic_energy(X - e.reshape(X.shape))) / (2 * h)
    assert np.allclose(g, f, rtol=1e-6, atol=1e-8)


def test_mass_and_kinetic_energy():
    s = tf.Structure([[0, 0], [1, 0]], [[0, 1]], "bar", axial_stiffness=1.0, node_mass=[2.0, 3.0])
    asm = tf.Assembler(s)
    assert np.array_equal(asm.lumped_mass(), [2, 2, 3, 3])
    assert asm.kinetic_energy([[1, 0], [0, 2]]) == pytest.approx(0.5 * 2 + 0.5 * 3 * 4)


def test_positions_shape_error():
    s = tf.Structure([[0, 0], [1, 0]], [[0, 1]], "bar", axial_stiffness=1.0)
    with pytest.raises(tf.ValidationError, match=r"x: expected positions of shape \(2, 2\)"):
        tf.Assembler(s).internal_force(np.zeros((3, 2)))


def test_tangent_is_csr_and_reuses_pattern(rng):
    X = rng.uniform(-1, 1, size=(4, 2))
    s = tf.Structure(X, [[0, 1], [1, 2], [2, 3]], "bar", axial_stiffness=1.0)
    asm = tf.Assembler(s)
    K1 = asm.tangent_stiffness(X)
    K2 = asm.tangent_stiffness(X + 0.01)
    assert sp.isspmatrix_csr(K1)
    assert np.array_equal(K1.indices, K2.indices) and np.array_equal(K1.indptr, K2.indptr)


def test_stretch_from_displacements_keeps_digits_far_from_the_origin():
    """A prestressed stiff bar and a cable at coordinates ~1e3 m, displaced by ~1e-7 m: the forces from
    displacements match an extended-precision evaluation of the same (rounded) geometry to 1e-10, while the
    difference of two lengths from coordinates loses ~6 digits."""
    X0 = np.array([[0.0, 0.0], [0.02, 0.01], [0.04, -0.01]]) + 1e3
    members = np.array([[0, 1], [1, 2]])
    L = np.linalg.norm(X0[members[:, 1]] - X0[members[:, 0]], axis=1)
    s = tf.Structure(X0, members, ["bar", "cable"], stiffness=[1e7, 2e3], rest_length=L / (1 + np.array(
        [-1e-5, 1e-5])), node_mass=1.0)
    U = np.array([[0.0, 0.0], [1e-7, -2e-7], [3e-7, -4e-7]])  # bar and cable both stay loaded
    xl = s.nodes.astype(np.longdouble) + U.astype(np.longdouble)  # extended precision reference
    d = xl[members[:, 1]] - xl[members[:, 0]]
    exact = np.array([1e7, 2e3], dtype=np.longdouble) * (np.sqrt((d * d).sum(axis=1)) - s.rest_length)
    asm = tf.Assembler(s)
    good = asm.member_state(s.nodes + U, displacement=U).force
    bad = asm.member_state(s.nodes + U).force
    err_good = float(np.max(np.abs(good - exact) / np.abs(exact)))
    err_bad = float(np.max(np.abs(bad - exact) / np.abs(exact)))
    assert err_good < 1e-10 and err_bad > 1e3 * err_good, (err_good, err_bad)

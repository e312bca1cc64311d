import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

import tensfem as tf
from tensfem.linalg import PARDISO_LIMIT, SymbolicCache, factorize, have_cholmod, have_pardiso

needs_pardiso = pytest.mark.skipif(not have_pardiso(), reason="MKL (tensfem[pardiso]) not installed")
METHODS = ["dense", "superlu", pytest.param("cholmod", marks=pytest.mark.skipif(
    not have_cholmod(), reason="scikit-sparse not installed")),
    pytest.param("pardiso", marks=needs_pardiso)]
LDL = "cholmod" if have_cholmod() else "superlu"  # what "pardiso" falls back to where K is not positive definite


def random_symmetric(n, n_neg, rng, density=0.05):
    """Sparse symmetric matrix with a known inertia: Q diag(w) Qᵀ with sparse-ish Q via Givens rotations."""
    w = np.concatenate([-rng.uniform(1, 10, n_neg), rng.uniform(1, 10, n - n_neg)])
    A = sp.diags(w).tocsr()
    for _ in range(3 * n):  # congruence transforms keep the inertia (Sylvester)
        i, j = rng.choice(n, 2, replace=False)
        T = sp.identity(n, format="lil")
        T[i, j] = rng.uniform(-1, 1)
        T = T.tocsr()
        A = (T @ A @ T.T).tocsr()
    return A


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n_neg", [0, 1, 7])
def test_solve_and_inertia(method, n_neg, rng):
    A = random_symmetric(60, n_neg, rng)
    F = factorize(A, method=method)
    b = rng.normal(size=60)
    assert np.allclose(A @ F.solve(b), b, rtol=1e-8, atol=1e-8)
    assert F.inertia.negative == n_neg
    assert F.inertia.positive == 60 - n_neg
    assert F.method == (LDL if method == "pardiso" and n_neg else method)


@pytest.mark.parametrize("method", METHODS)
def test_singular_raises(method):
    A = sp.diags([1.0, 0.0, 2.0]).tocsc()
    with pytest.raises(tf.SolverError):
        factorize(A, method=method)


def test_auto_picks_dense_for_small_and_sparse_for_large(rng):
    assert factorize(sp.identity(10), "auto").method == "dense"
    mid = factorize(sp.identity(1000, format="csc"), "auto").method
    assert mid == ("cholmod" if have_cholmod() else "pardiso" if have_pardiso() else "superlu")
    big = factorize(sp.identity(PARDISO_LIMIT, format="csc"), "auto").method
    assert big == ("pardiso" if have_pardiso() else mid)


def test_bad_method():
    with pytest.raises(tf.ValidationError, match="method: unknown method 'lu'"):
        factorize(sp.identity(3), "lu")  # type: ignore[arg-type]


def test_tangent_inertia_of_compressed_column():
    """A bar compressed beyond its lateral spring's buckling load has one negative eigenvalue."""
    # vertical bar 0-1 (pinned at 0), top node 1 held laterally by a soft spring to node 2
    X = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    fixed = np.array([[True, True], [False, False], [True, True]])
    s = tf.Structure(X, [[0, 1], [1, 2]], "bar", axial_stiffness=[1e6, 1.0], fixed=fixed)
    asm = tf.Assembler(s)
    # P = 0.1 … 10 N against P_cr ≈ k_s L = 1 N
    for top, n_neg in ((1 - 1e-7, 0), (1 - 5e-7, 0), (1 - 2e-6, 1), (1 - 1e-5, 1)):
        x = X.copy()
        x[1, 1] = top
        K = asm.tangent_stiffness(x, reduced=True)
        assert factorize(K).inertia.negative == n_neg, top


@pytest.mark.skipif(not have_cholmod(), reason="scikit-sparse not installed")
@pytest.mark.parametrize("n_neg", [0, 1, 7])
def test_cholmod_with_a_symbolic_cache(n_neg, rng):
    """One analysis per pattern: new values are factorized numerically only, and solve and inertia stay right."""
    cache = SymbolicCache()
    A = random_symmetric(80, n_neg, rng)
    for scale in (1.0, 2.0, 0.5):  # same pattern, new values: numeric factorization only
        F = factorize(scale * A, "cholmod", cache=cache)
        b = rng.normal(size=80)
        assert np.allclose(F.solve(b), np.linalg.solve(scale * A.toarray(), b), rtol=1e-9, atol=1e-12)
        assert (F.inertia.negative, F.inertia.positive) == (n_neg, 80 - n_neg)
    assert cache.n_analyses == 1
    factorize(random_symmetric(80, n_neg, rng), "cholmod", cache=cache)  # another pattern: analysed afresh
    assert cache.n_analyses == 2
    with pytest.raises(tf.SolverError):
        factorize(sp.diags([1.0, 0.0, 2.0]).tocsc(), "cholmod", cache=SymbolicCache())


@needs_pardiso
def test_pardiso_analyses_a_pattern_once_per_live_factorization(rng):
    """New values of one pattern are factorized numerically only; a factorization in use keeps its handle, one that
    is gone gives it back; the solves of two live factorizations stay apart."""
    cache = SymbolicCache()
    A = random_symmetric(90, 0, rng)
    b = rng.normal(size=90)
    F1 = factorize(A, "pardiso", cache=cache)
    F2 = factorize(2.0 * A, "pardiso", cache=cache)  # F1 alive: a second handle
    assert cache.n_analyses == 2
    assert np.allclose(F1.solve(b), np.linalg.solve(A.toarray(), b), rtol=1e-10, atol=1e-13)
    assert np.allclose(F2.solve(b), np.linalg.solve(2.0 * A.toarray(), b), rtol=1e-10, atol=1e-13)
    del F1, F2
    for scale in (0.5, 3.0, 7.0):  # each factorization dropped before the next: the two handles serve them all
        F = factorize(scale * A, "pardiso", cache=cache)
        assert np.allclose(F.solve(b), np.linalg.solve(scale * A.toarray(), b), rtol=1e-10, atol=1e-13)
        assert F.method == "pardiso" and F.inertia.positive == 90
        del F
    assert cache.n_analyses == 2
    x1 = factorize(A, "pardiso", cache=cache).solve(b)
    x2 = factorize(A, "pardiso", cache=SymbolicCache()).solve(b)
    assert np.array_equal(x1, x2)  # the same matrix gives the same bits


@needs_pardiso
def test_pardiso_hands_indefinite_matrices_to_ldl(rng):
    """Cholesky fails where K is not positive definite: the L D Lᵀ gives its inertia, the next factorization of the
    pattern goes straight to L D Lᵀ, and one without negative pivots sends the next back to the Cholesky."""
    cache = SymbolicCache()
    A = random_symmetric(70, 0, rng)
    shifted = A - 1.5 * sp.identity(70, format="csr")  # same pattern (the diagonal is stored): some eigenvalues < 0
    n_neg = int(np.sum(np.linalg.eigvalsh(shifted.toarray()) < 0))
    assert n_neg > 0
    seq = [(shifted, LDL), (A, LDL), (A, "pardiso"), (shifted, LDL)]
    for M, method in seq:
        F = factorize(M, "pardiso", cache=cache)
        assert F.method == method
        assert F.inertia.negative == (n_neg if M is shifted else 0)
    with pytest.raises(tf.SolverError):
        factorize(sp.diags([1.0, 0.0, 2.0]).tocsr(), "pardiso")
    no_diagonal = sp.csr_matrix(([1.0, 1.0, 1.0], ([0, 0, 1], [0, 1, 0])), shape=(2, 2))  # K₁₁ = 0, not stored
    F = factorize(no_diagonal, "pardiso")  # eigenvalues (1 ± √5)/2
    assert (F.method, F.inertia.negative, F.inertia.positive) == (LDL, 1, 1)


@needs_pardiso
def test_pardiso_needs_its_library():
    """Without MKL's library, "pardiso" is refused by name and "auto" uses the others."""
    code = ("import scipy.sparse as sp, tensfem as tf\n"
            "assert not tf.linalg.have_pardiso()\n"
            "print(tf.factorize(sp.identity(20000, format='csc')).method)\n"
            "try:\n    tf.factorize(sp.identity(500, format='csc'), 'pardiso')\n"
            "except tf.ValidationError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "TENSFEM_MKL_RT": ""})
    assert out.returncode == 0, out.stderr
    first, second = out.stdout.strip().splitlines()
    assert first == LDL
    assert second.startswith("method: 'pardiso' requested but")


def test_the_lowest_eigenvalue_alone_is_the_one_with_its_vector():
    from tensfem.linalg import lowest_eigenvalue, lowest_eigenvalue_only

    rng = np.random.default_rng(5)
    for n in (1, 21, 300):
        A = rng.normal(size=(n, n))
        A = A + A.T
        scale = float(np.abs(A).max())
        assert lowest_eigenvalue_only(A) == pytest.approx(lowest_eigenvalue(A)[0], abs=1e-13 * n * scale)
        assert lowest_eigenvalue_only(sp.csr_matrix(A)) == lowest_eigenvalue_only(A)

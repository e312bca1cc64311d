import numpy as np
import pytest
import scipy.sparse as sp

import tensfem as tf
from tensfem.linalg import factorize, have_cholmod

METHODS = ["dense", "superlu", pytest.param("cholmod", marks=pytest.mark.skipif(
    not have_cholmod(), reason="scikit-sparse not installed"))]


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
    assert F.method == method


@pytest.mark.parametrize("method", METHODS)
def test_singular_raises(method):
    A = sp.diags([1.0, 0.0, 2.0]).tocsc()
    with pytest.raises(tf.SolverError):
        factorize(A, method=method)


def test_auto_picks_dense_for_small_and_sparse_for_large(rng):
    assert factorize(sp.identity(10), "auto").method == "dense"
    big = factorize(sp.identity(1000, format="csc"), "auto").method
    assert big == ("cholmod" if have_cholmod() else "superlu")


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
    from tensfem.linalg import SymbolicCache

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

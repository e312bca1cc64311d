"""A fused explicit step for truss models and the tabulated-law chain (numba, optional ``fast`` extra) with a
numpy fallback.

One pass over the members computes the axial forces and scatters them to the nodes, one pass over the DOFs
applies a kick or a drift; no array is allocated per step. The operation order reproduces the numpy path
(`members.kinematics` → `nodal_force` as two ordered sums → `f_ext − f_int` → kick/drift), so both agree to
round-off. Energies are not computed here: ``simulate`` evaluates them only at its audit steps.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["fused_available", "make_fused_stepper"]

FloatArray = NDArray[np.float64]


@functools.cache
def fused_available() -> bool:
    try:
        import numba  # noqa: F401
    except Exception:
        return False
    return True


def _kernels() -> Any:
    """The serial time loop (bars/cables and the chain law; see :mod:`._numba_kernels`)."""
    from . import _numba_kernels

    return _numba_kernels.run


def _parallel_kernels() -> Any:
    """The threaded time loop (truss models)."""
    from . import _numba_kernels

    return _numba_kernels.run_parallel


def _incidence(end: NDArray[np.int64], n_nodes: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    order = np.argsort(end, kind="stable")  # members of each node in increasing index order
    ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(end, minlength=n_nodes), out=ptr[1:])
    return ptr, order.astype(np.int64)


def make_fused_stepper(model: Any, scheme: Any, parallel: bool = False) -> Callable[..., tuple[int, bool]]:
    """``step(x, v, a, a_valid, n_steps, h) -> (force evaluations, a_valid)``, advancing x, v, a in place.

    ``parallel=True`` uses numba threads (member loop and node gather; truss models only); results are identical.
    """
    from ..errors import ValidationError
    from .model import ChainModel

    s = model.structure
    kinds = np.array([0 if kind == "drift" else 1 for kind, _ in scheme.ops], dtype=np.int64)
    coefs = np.array([c for _, c in scheme.ops], dtype=np.float64)
    f_ext = np.ascontiguousarray(model.f_ext)
    inv_m = np.ascontiguousarray(model.inv_mass)
    free = np.ascontiguousarray(~s.fixed)
    members = np.ascontiguousarray(s.members)
    b0 = np.zeros(model.shape)
    b1 = np.zeros(model.shape)
    args: tuple[Any, ...]
    if isinstance(model, ChainModel):
        if parallel:
            raise ValidationError("backend", "the chain has no threaded kernel; use backend='numba'")
        law = model.law
        p = law._pchip
        if p.c.shape[0] != 4:
            raise ValidationError("ChainModel.law", "the fused kernel expects a cubic (PCHIP) table")
        prm = np.array([law.eps_cut, law.f_cut, law.slope,
                        law.lock_strain if law.lock_strain is not None else 0.0, law.lock_slope,
                        (p.x.size - 1) / p.x[-1]])
        args = (b0, b1, members, np.ones(s.n_members), np.ascontiguousarray(s.rest_length),
                np.zeros(s.n_members, dtype=bool), f_ext, inv_m, free, True, np.ascontiguousarray(p.x),
                np.ascontiguousarray(p.c), prm)
    else:
        args = (b0, b1, members, np.ascontiguousarray(s.stiffness), np.ascontiguousarray(s.rest_length),
                np.ascontiguousarray(s.is_cable), f_ext, inv_m, free, False, np.zeros(2), np.zeros((4, 1)),
                np.zeros(6))
    run = _kernels()
    if parallel:
        return _parallel_stepper(model, kinds, coefs, members, f_ext, inv_m, free)

    def step(x: FloatArray, v: FloatArray, a: FloatArray, a_valid: bool, n_steps: int, h: float
             ) -> tuple[int, bool]:
        n, valid = run(x, v, a, a_valid, n_steps, h, kinds, coefs, *args)
        return int(n), bool(valid)

    return step


def _parallel_stepper(model: Any, kinds: NDArray[np.int64], coefs: FloatArray, members: NDArray[np.int64],
                      f_ext: FloatArray, inv_m: FloatArray, free: NDArray[np.bool_]
                      ) -> Callable[..., tuple[int, bool]]:
    s = model.structure
    k = np.ascontiguousarray(s.stiffness)
    rest = np.ascontiguousarray(s.rest_length)
    is_cable = np.ascontiguousarray(s.is_cable)
    prun = _parallel_kernels()
    w = np.zeros((members.shape[0], model.shape[1]))
    p1, i1 = _incidence(members[:, 1], model.shape[0])
    p0, i0 = _incidence(members[:, 0], model.shape[0])

    def pstep(x: FloatArray, v: FloatArray, a: FloatArray, a_valid: bool, n_steps: int, h: float
              ) -> tuple[int, bool]:
        n, valid = prun(x, v, a, a_valid, n_steps, h, kinds, coefs, w, members, k, rest, is_cable, f_ext,
                        inv_m, free, p1, i1, p0, i0)
        return int(n), bool(valid)

    return pstep

"""LAPACK's gesv (LU) and posv (Cholesky) for compiled kernels: scipy's own routines, the
ones ``scipy.linalg.get_lapack_funcs`` wraps, so a kernel solves bit for bit as that call
does (tests/test_estimation_kernels.py).

The routines are registered with LLVM by name (not as ctypes pointers) so that the
kernels that call them can be cached on disk like every other kernel of wmm_qp.
"""

from __future__ import annotations

import llvmlite.binding as ll
import numba
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

for _name in ("dgesv", "dposv"):
    ll.add_symbol(
        f"wmm_qp_{_name}", get_cython_function_address("scipy.linalg.cython_lapack", _name)
    )
_vp = types.voidptr
# dgesv(n, nrhs, a, lda, ipiv, b, ldb, info); dposv(uplo, n, nrhs, a, lda, b, ldb, info)
_dgesv = types.ExternalFunction("wmm_qp_dgesv", types.void(*(_vp,) * 8))
_dposv = types.ExternalFunction("wmm_qp_dposv", types.void(*(_vp,) * 8))


@numba.njit(cache=True)
def gesv(a_f, b):  # pragma: no cover - compiled
    """Solve a x = b by LU with partial pivoting; ``a_f`` (n x n, Fortran order) is
    overwritten by its factors, ``b`` (n) by x. Returns LAPACK's info (> 0: singular)."""
    iw = np.empty(4 + a_f.shape[0], dtype=np.int32)  # n, nrhs, info, ipiv...
    iw[0], iw[1], iw[2] = a_f.shape[0], 1, 0
    ipiv = iw[3:]
    _dgesv(iw[0:].ctypes, iw[1:].ctypes, a_f.ctypes, iw[0:].ctypes, ipiv.ctypes, b.ctypes,
           iw[0:].ctypes, iw[2:].ctypes)  # fmt: skip
    return iw[2]


@numba.njit(cache=True)
def posv_upper(a_f, b):  # pragma: no cover - compiled
    """Solve a x = b for a symmetric positive definite ``a_f`` (n x n, Fortran order, its
    upper triangle read and overwritten by the Cholesky factor), ``b`` (n) overwritten
    by x. Returns LAPACK's info (> 0: not positive definite)."""
    iw = np.empty(3, dtype=np.int32)  # n, nrhs, info
    iw[0], iw[1], iw[2] = a_f.shape[0], 1, 0
    uplo = np.full(1, ord("U"), dtype=np.uint8)
    _dposv(uplo.ctypes, iw[0:].ctypes, iw[1:].ctypes, a_f.ctypes, iw[0:].ctypes, b.ctypes,
           iw[0:].ctypes, iw[2:].ctypes)  # fmt: skip
    return iw[2]

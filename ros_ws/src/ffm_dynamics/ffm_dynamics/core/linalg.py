# SPDX-License-Identifier: Apache-2.0
"""Small dense SVDs and inverses through LAPACK directly (``dgesvd``, falling back to ``dgesdd``).

For the 6 x 7 and 12 x 13 matrices of a tick, ``dgesvd`` is the faster routine and NumPy's
wrapper costs more than either.
"""

import numpy as np
from scipy.linalg import lapack

__all__ = ['inverse', 'singular_values', 'svd_full']


def svd_full(a):
    """``(U, s, Vt)`` of ``a`` (m x n, m <= n), ``Vt`` square (n x n), descending ``s``."""
    u, s, vt, info = lapack.dgesvd(a, compute_uv=1, full_matrices=1)
    if info != 0:
        u, s, vt, info = lapack.dgesdd(a, compute_uv=1, full_matrices=1)
        if info != 0:
            raise np.linalg.LinAlgError(f'SVD did not converge (LAPACK info {info})')
    return u, s, vt


def singular_values(a):
    """Singular values of ``a``, descending."""
    s, info = lapack.dgesvd(a, compute_uv=0)[1::2]
    if info != 0:
        s, info = lapack.dgesdd(a, compute_uv=0)[1::2]
        if info != 0:
            raise np.linalg.LinAlgError(f'SVD did not converge (LAPACK info {info})')
    return s


def inverse(a):
    """Inverse of the square matrix ``a`` by LU (``dgetrf`` + ``dgetri``); ``None`` if singular."""
    lu, piv, info = lapack.dgetrf(a)
    if info != 0:
        return None
    inv, info = lapack.dgetri(lu, piv)
    return inv if info == 0 else None

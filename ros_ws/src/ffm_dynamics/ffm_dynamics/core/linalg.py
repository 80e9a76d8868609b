"""Small dense linear algebra through LAPACK directly (the NumPy wrappers cost more)."""

import numpy as np
from scipy.linalg import lapack

__all__ = ['singular_values', 'svd_full']


def svd_full(a):
    """``(U, s, Vt)`` of ``a`` (m x n, m <= n), ``Vt`` square (n x n), descending ``s``."""
    u, s, vt, info = lapack.dgesdd(a, compute_uv=1, full_matrices=1)
    if info != 0:
        u, s, vt, info = lapack.dgesvd(a, compute_uv=1, full_matrices=1)
        if info != 0:
            raise np.linalg.LinAlgError(f'SVD did not converge (LAPACK info {info})')
    return u, s, vt


def singular_values(a):
    """Singular values of ``a``, descending."""
    s, info = lapack.dgesdd(a, compute_uv=0)[1::2]
    if info != 0:
        s, info = lapack.dgesvd(a, compute_uv=0)[1::2]
        if info != 0:
            raise np.linalg.LinAlgError(f'SVD did not converge (LAPACK info {info})')
    return s

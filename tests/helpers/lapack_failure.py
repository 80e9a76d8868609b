# SPDX-License-Identifier: Apache-2.0
"""LAPACK's SVDs made to fail on demand, as the compiled tick and SciPy's wrappers see them.

The compiled tick (``ffm_dynamics_core_cpp``) takes ``dgesvd`` and ``dgesdd`` from SciPy's
``scipy.linalg.cython_lapack`` capsules when a core is built; the NumPy reference calls them
through ``scipy.linalg.lapack``. :func:`install` replaces both: while ``failing()`` is true a
call sets LAPACK's ``info = 1`` ("did not converge"), as LAPACK itself does on a matrix it
cannot decompose; otherwise the real routine runs. Cores built after :func:`install` see it.
"""

import ctypes

import scipy.linalg.cython_lapack
from scipy.linalg import lapack

NAMES = ('dgesvd', 'dgesdd')
# dgesvd's and dgesdd's C signatures: 14 pointers each, info last.
_ROUTINE = ctypes.CFUNCTYPE(None, *[ctypes.c_void_p] * 14)
_CAPSULE_NAME = ctypes.c_char_p(b'ffm_dynamics test: LAPACK failing on demand')
_new_capsule = ctypes.pythonapi.PyCapsule_New
_new_capsule.restype = ctypes.py_object
_new_capsule.argtypes = (ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p)
_capsule_pointer = ctypes.pythonapi.PyCapsule_GetPointer
_capsule_pointer.restype = ctypes.c_void_p
_capsule_pointer.argtypes = (ctypes.py_object, ctypes.c_char_p)
_capsule_name = ctypes.pythonapi.PyCapsule_GetName
_capsule_name.restype = ctypes.c_char_p
_capsule_name.argtypes = (ctypes.py_object,)


class Installed:
    """What :func:`install` changed; keep it alive while cores use the routines."""

    def __init__(self, failing):
        self.calls = 0
        self.failed = 0
        self._failing = failing
        self._saved = []
        self._keep = []

    def _capsule(self, original):
        real = _ROUTINE(_capsule_pointer(original, _capsule_name(original)))

        def routine(*args):
            self.calls += 1
            if self._failing():
                self.failed += 1
                ctypes.cast(args[-1], ctypes.POINTER(ctypes.c_int))[0] = 1
                return
            real(*args)
        callback = _ROUTINE(routine)
        self._keep += [real, callback]
        return _new_capsule(ctypes.cast(callback, ctypes.c_void_p), _CAPSULE_NAME, None)

    def _wrapper(self, original):
        def wrapped(*args, **kwargs):
            result = original(*args, **kwargs)
            if self._failing():
                self.failed += 1
                return (*result[:-1], 1)
            return result
        return wrapped

    def restore(self):
        """Put the original routines back for cores built from now on."""
        for table, name, original in reversed(self._saved):
            if isinstance(table, dict):
                table[name] = original
            else:
                setattr(table, name, original)
        self._saved.clear()


def install(failing, names=NAMES) -> Installed:
    """Make ``names`` (of ``dgesvd``, ``dgesdd``) report non-convergence while ``failing()``
    is true."""
    installed = Installed(failing)
    capi = scipy.linalg.cython_lapack.__pyx_capi__
    for name in names:
        installed._saved.append((capi, name, capi[name]))
        capi[name] = installed._capsule(capi[name])
        installed._saved.append((lapack, name, getattr(lapack, name)))
        setattr(lapack, name, installed._wrapper(getattr(lapack, name)))
    return installed

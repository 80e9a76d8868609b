# SPDX-License-Identifier: Apache-2.0
"""Run a node's main with LAPACK failing while a trigger file exists (tests only).

    python failing_lapack.py TRIGGER MODULE [ARGS...]

While the file ``TRIGGER`` exists, ``scipy.linalg.lapack.dgesvd`` and ``dgesdd`` (the SVDs
``ffm_dynamics.core.linalg`` calls) return ``info = 1`` ("did not converge"), as LAPACK
itself does on a matrix it cannot decompose, and ``numpy.linalg.solve`` (LAPACK's ``gesv``,
which the simulator's tracker calls) raises ``LinAlgError`` as NumPy does for a singular
matrix. Then ``MODULE`` runs as ``python -m MODULE ARGS...`` would run it.
"""

import os
import runpy
import sys

import numpy as np
from scipy.linalg import lapack


def _failing_while(trigger, routine):
    def wrapped(*args, **kwargs):
        result = routine(*args, **kwargs)
        if os.path.exists(trigger):
            return (*result[:-1], 1)
        return result
    return wrapped


def _raising_while(trigger, routine):
    def wrapped(*args, **kwargs):
        if os.path.exists(trigger):
            raise np.linalg.LinAlgError('Singular matrix')
        return routine(*args, **kwargs)
    return wrapped


def main():
    trigger, module, *args = sys.argv[1:]
    for name in ('dgesvd', 'dgesdd'):
        setattr(lapack, name, _failing_while(trigger, getattr(lapack, name)))
    np.linalg.solve = _raising_while(trigger, np.linalg.solve)
    sys.argv = [module, *args]
    runpy.run_module(module, run_name='__main__', alter_sys=True)


if __name__ == '__main__':
    main()

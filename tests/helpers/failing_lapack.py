# SPDX-License-Identifier: Apache-2.0
"""Run a node's main with LAPACK failing while a trigger file exists (tests only).

    python failing_lapack.py TRIGGER MODULE [ARGS...]

While the file ``TRIGGER`` exists, LAPACK's ``dgesvd`` and ``dgesdd`` (the SVDs of the tick,
see :mod:`helpers.lapack_failure`) report ``info = 1`` ("did not converge"), and
``numpy.linalg.solve`` (LAPACK's ``gesv``, which the simulator's tracker calls) raises
``LinAlgError`` as NumPy does for a singular matrix. Then ``MODULE`` runs as
``python -m MODULE ARGS...`` would run it.
"""

import os
import runpy
import sys

import lapack_failure
import numpy as np


def _raising_while(trigger, routine):
    def wrapped(*args, **kwargs):
        if os.path.exists(trigger):
            raise np.linalg.LinAlgError('Singular matrix')
        return routine(*args, **kwargs)
    return wrapped


def main():
    trigger, module, *args = sys.argv[1:]
    installed = lapack_failure.install(lambda: os.path.exists(trigger))
    np.linalg.solve = _raising_while(trigger, np.linalg.solve)
    sys.argv = [module, *args]
    runpy.run_module(module, run_name='__main__', alter_sys=True)
    del installed


if __name__ == '__main__':
    main()

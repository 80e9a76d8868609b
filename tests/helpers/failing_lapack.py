# SPDX-License-Identifier: Apache-2.0
"""Run a node's main with LAPACK's SVDs failing while a trigger file exists (tests only).

    python failing_lapack.py TRIGGER MODULE [ARGS...]

``scipy.linalg.lapack.dgesvd`` and ``dgesdd`` (the routines ``ffm_dynamics.core.linalg``
calls) are wrapped to return ``info = 1`` ("did not converge") while the file ``TRIGGER``
exists, as LAPACK itself does on a matrix it cannot decompose; then ``MODULE`` runs as
``python -m MODULE ARGS...`` would run it.
"""

import os
import runpy
import sys

from scipy.linalg import lapack


def _failing_while(trigger, routine):
    def wrapped(*args, **kwargs):
        result = routine(*args, **kwargs)
        if os.path.exists(trigger):
            return (*result[:-1], 1)
        return result
    return wrapped


def main():
    trigger, module, *args = sys.argv[1:]
    for name in ('dgesvd', 'dgesdd'):
        setattr(lapack, name, _failing_while(trigger, getattr(lapack, name)))
    sys.argv = [module, *args]
    runpy.run_module(module, run_name='__main__', alter_sys=True)


if __name__ == '__main__':
    main()

# SPDX-License-Identifier: Apache-2.0
"""Shared helpers: robots on their own base and on a 100 kg bus, and sampled states.

Draws come from fixed seeds. Each robot case is ``(name, base)`` with ``base`` 'own' (the
URDF's root link) or 'bus' (100 kg, inertia diag(10, 10, 10) kg m^2, the URDF's CoM).
"""

import functools

import numpy as np
import pinocchio as pin

from ffm_dynamics.core import DynamicsCore, load_robot
from ffm_dynamics.core.reference import ReferenceCore

N_CONFIGS = 200
SEED = 20190401
REDUNDANT_CASES = [('panda', 'own'), ('panda', 'bus'), ('xarm7', 'own'), ('xarm7', 'bus')]
ALL_CASES = REDUNDANT_CASES + [('ur5', 'own'), ('ur5', 'bus')]
BUS = {'base_mass': 100.0, 'base_inertia': [10.0, 10.0, 10.0]}
# Thresholds for identity tests: sigma_c3 = 0 never freezes, so every tick has a fresh ruler.
NO_FREEZE = {'sigma_c2': 0.04, 'sigma_c3': 0.0, 'lambda_j': 0.02}
# The identities hold for both cores: the compiled tick and the readable NumPy reference.
CORES = {'compiled': DynamicsCore, 'reference': ReferenceCore}


@functools.cache
def robot(name, base):
    """The loaded robot (cached: loading parses the URDF)."""
    return load_robot(name, **(BUS if base == 'bus' else {}))


def sample_states(model, count, seed):
    """``count`` states: arm within its limits, random base pose and twist, v ~ N(0, 1)."""
    rng = np.random.default_rng(seed)
    n = model.nv - 6
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    arm = lo + (hi - lo) * rng.random((count, n))
    quat = rng.standard_normal((count, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    pos = rng.uniform(-5.0, 5.0, (count, 3))
    qs = np.hstack((pos, quat, arm))
    vs = rng.standard_normal((count, model.nv))
    return list(zip(qs, vs))


@functools.cache
def states(name, base):
    """The ``N_CONFIGS`` sampled states of a case."""
    return sample_states(robot(name, base).model, N_CONFIGS, SEED)


@functools.cache
def ticks(name, base, core_kind='compiled'):
    """One first tick (fresh core of ``core_kind``, a key of CORES, never frozen) per sampled
    state."""
    core = CORES[core_kind](robot(name, base), **NO_FREEZE)
    out = []
    for q, v in states(name, base):
        core.reset()
        out.append(core.step(q, v))
    return out


def rel_err(a, b):
    """``max|a - b| / max(max|b|, 1e-300)``."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def along(model, q, v, dt):
    """``q`` moved by ``v dt`` on the configuration manifold."""
    return pin.integrate(model, q, v * dt)

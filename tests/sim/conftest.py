# SPDX-License-Identifier: Apache-2.0
"""Robots and random states shared by the simulator tests (fixed seeds)."""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import load_robot

# As config/ffm_dynamics.yaml: a 100 kg bus, CoM at the base origin, inertia diag(10, 10, 10).
BUS = {'base_mass': 100.0, 'base_com': [0.0, 0.0, 0.0], 'base_inertia': [10.0, 10.0, 10.0]}

# The three one-arm robots, each with its URDF base and on a 100 kg bus; the three with two
# end effectors (two arms; tiago_pro's on a lift, talos's on legs and torso) on the bus.
CASES = ([(name, base) for name in ('panda', 'xarm7', 'ur5') for base in ('urdf', 'bus')]
         + [(name, 'bus') for name in ('baxter', 'tiago_pro', 'talos')])


def robot_for(name, base):
    """A robot on its URDF base (``'urdf'``) or on the 100 kg bus (``'bus'``)."""
    return load_robot(name, **(BUS if base == 'bus' else {}))


@pytest.fixture(scope='session', params=CASES, ids=[f'{n}-{b}' for n, b in CASES])
def any_robot(request):
    """Each shipped robot: the one-arm ones on their URDF base and on the bus, the others on
    the bus."""
    return robot_for(*request.param)


@pytest.fixture(scope='session')
def panda_bus():
    """The default robot of the demo: the panda on a 100 kg bus."""
    return robot_for('panda', 'bus')


def _random_states(model, count, seed):
    """``count`` random ``(q, v)``: any attitude, joints in [-pi, pi], speeds ~ 1 (SI)."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q = pin.randomConfiguration(model, -np.pi * np.ones(model.nq), np.pi * np.ones(model.nq))
        q[0:3] = rng.normal(size=3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        states.append((q, rng.normal(size=model.nv)))
    return states


@pytest.fixture(scope='session')
def random_states():
    """``random_states(model, count, seed)``: a list of random ``(q, v)`` (fixed seed)."""
    return _random_states


@pytest.fixture(scope='session')
def load_case():
    """``load_case(name, base)``: a robot on its URDF base (``'urdf'``) or the bus (``'bus'``)."""
    return robot_for

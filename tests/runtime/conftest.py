# SPDX-License-Identifier: Apache-2.0
"""The panda on the default bus, and a fresh core of it per test."""

import pytest

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, load_robot


@pytest.fixture(scope="session")
def robot():
    return load_robot("panda", base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])


@pytest.fixture
def core(robot):
    return DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"])

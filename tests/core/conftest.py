# SPDX-License-Identifier: Apache-2.0
"""Fixtures of the core tests: the robot cases of core_cases."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the helpers module next to this file

from core_cases import ALL_CASES, CORES, REDUNDANT_CASES  # noqa: E402


@pytest.fixture(params=ALL_CASES, ids=lambda c: '-'.join(c))
def case(request):
    """Every robot and base."""
    return request.param


@pytest.fixture(params=REDUNDANT_CASES, ids=lambda c: '-'.join(c))
def redundant_case(request):
    """The 7-DOF robots (self-motion identities)."""
    return request.param


@pytest.fixture(params=list(CORES))
def core_kind(request):
    """Which core ticks: 'compiled' (DynamicsCore) or 'reference' (ReferenceCore)."""
    return request.param

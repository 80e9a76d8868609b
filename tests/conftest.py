# SPDX-License-Identifier: Apache-2.0
"""Suite-wide set-up: every run talks DDS on a domain of its own, on this host only."""

import os
import pathlib
import random

import pytest

# Chosen before any test or child process starts, so nodes started by the tests inherit it and
# two suites running at once on one machine do not hear each other.
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 200)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture(scope="session")
def tests_dir() -> str:
    """This folder: the working directory of child processes that import the helpers."""
    return str(pathlib.Path(__file__).parent)

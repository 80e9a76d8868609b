# SPDX-License-Identifier: Apache-2.0
"""Suite-wide set-up: every run talks DDS on a domain of its own, on this host only."""

import os
import pathlib
import random

import pytest

# Chosen before any test or child process starts, so nodes started by the tests inherit it and
# two suites running at once on one machine do not hear each other. Linux's safe domains are
# 0-101 (above, DDS's ports reach the ephemeral range). The run draws a base (or takes the
# user's ROS_DOMAIN_ID); pytest-xdist's worker gwN talks on base + N, and has base +
# MAX_WORKERS + N spare for a test that needs a second, silent domain: no worker of the run
# hears another's (make test runs at most MAX_WORKERS).
MAX_WORKERS = 8
_base = int(os.environ.setdefault(
    "FFM_TEST_DOMAIN_BASE",
    os.environ.get("ROS_DOMAIN_ID")
    or str(random.SystemRandom().randint(1, 101 - 2 * MAX_WORKERS))))
_worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
os.environ["ROS_DOMAIN_ID"] = str(_base + _worker)
os.environ["FFM_TEST_SPARE_DOMAIN"] = str(_base + MAX_WORKERS + _worker)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture(scope="session")
def tests_dir() -> str:
    """This folder: the working directory of child processes that import the helpers."""
    return str(pathlib.Path(__file__).parent)


def _length(item) -> float:
    """The seconds of worker time a ``long`` marker gives its file (0 unmarked)."""
    marker = item.get_closest_marker("long")
    return marker.args[0] if marker else 0.0


def pytest_collection_modifyitems(config, items):
    """The files marked ``long`` first, the longest first, the rest in their order. ``make
    test`` hands whole files to its workers in the order of this list, each worker holding the
    next one while it runs one (pytest-xdist's ``--dist loadfile --no-loadscope-reorder``): a
    file of minutes started last would run on alone after the others have finished, and two
    of the longest given to one worker would leave the other with the rest."""
    items.sort(key=lambda item: -_length(item))

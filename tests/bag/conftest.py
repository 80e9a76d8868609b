# SPDX-License-Identifier: Apache-2.0
"""Fixtures of the bag tests: the fixture bag analyzed once per session by ``ffm-analyze``."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from bagtools import FIXTURE, read_bag, run_tool  # noqa: E402


@pytest.fixture(scope="session")
def analyzed(tmp_path_factory):
    """``ffm-analyze`` of the fixture: paths of its bag, CSV, plots, and the bags' contents."""
    root = tmp_path_factory.mktemp("analyzed")
    done = run_tool("ffm-analyze", FIXTURE, "-o", root / "out.mcap", "--csv", root / "ticks.csv",
                    "--plot", root / "plots")
    assert done.returncode == 0, done.stderr
    return {"bag": root / "out", "csv": root / "ticks.csv", "plots": root / "plots",
            "stdout": done.stdout, "outputs": read_bag(root / "out"),
            "inputs": read_bag(FIXTURE)}

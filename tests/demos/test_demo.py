# SPDX-License-Identifier: Apache-2.0
"""`make demo`: simulator and node as processes, a live view, plots, a clean end (also Ctrl-C)."""

import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from helpers.processes import Process

ROOT = Path(__file__).resolve().parents[2]


def _children_of(marker: str):
    """PIDs of processes whose command line contains ``marker`` (a per-test params file)."""
    found = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True)
    return [int(pid) for pid in found.stdout.split()]


@pytest.fixture
def params_file(tmp_path):
    """A copy of the default parameters at a path unique to the test, to find its children."""
    path = tmp_path / "demo_params.yaml"
    shutil.copy(ROOT / "config" / "ffm_dynamics.yaml", path)
    return path


def test_make_demo_shows_all_three_tiers_writes_plots_and_exits_cleanly(tmp_path, params_file):
    out = tmp_path / "plots"
    # The demo watches for a wall-clock time: its start-up (3 s on a quiet machine, several
    # times that with a busy process on each core and builds beside it) plus the first
    # approach to the singularity, which reaches the frozen tier 1.5 s into the simulated pass
    # (real time, later if the machine cannot keep up). 30 s: room for a machine 2.6x slower,
    # loaded.
    done = subprocess.run(
        ["make", "--no-print-directory", "demo", "DEMO_SECONDS=30", f"DEMO_OUTPUT={out}",
         f"DEMO_PARAMS={params_file}"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "tiers seen: EXACT, DAMPED, FROZEN" in done.stdout, done.stdout
    assert "sigma_G" in done.stdout and "ticks/s" in done.stdout
    for name in ("conditioning.png", "self_motion.png"):
        assert (out / name).stat().st_size > 10_000
    assert not _children_of(str(params_file))


def test_ctrl_c_stops_the_demo_and_its_nodes(tmp_path, params_file):
    demo = Process(["python", "-m", "ffm_dynamics.demos.demo", "--seconds", "120", "--output",
                    str(tmp_path / "plots"), "--params-file", str(params_file)])
    try:
        deadline = time.monotonic() + 120  # only a hang: start-up of both nodes, loaded
        while "sigma_G" not in demo.output:
            assert time.monotonic() < deadline, demo.output
            assert demo.popen.poll() is None, demo.output
            time.sleep(0.2)
        assert len(set(_children_of(str(params_file))) - {demo.popen.pid}) == 2  # sim, node
        demo.popen.send_signal(signal.SIGINT)
        assert demo.wait(timeout=30) == 0, demo.output
    finally:
        demo.stop()
    assert "interrupted" in demo.output
    assert (tmp_path / "plots" / "conditioning.png").exists()
    assert not _children_of(str(params_file))

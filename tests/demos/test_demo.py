# SPDX-License-Identifier: Apache-2.0
"""`make demo`: simulator and node as processes, a live view, plots, a clean end (also Ctrl-C)."""

import fcntl
import os
import pty
import re
import select
import shutil
import signal
import struct
import subprocess
import termios
import time
from pathlib import Path

import pytest

from helpers.processes import Process

pytestmark = pytest.mark.long(65)

ROOT = Path(__file__).resolve().parents[2]


def _children_of(marker: str):
    """PIDs of processes whose command line contains ``marker`` (a per-test params file)."""
    found = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True)
    return [int(pid) for pid in found.stdout.split()]


def _params_copy(tmp_path, name):
    """A copy of ``config/NAME`` at a path unique to the test, to find its children by."""
    path = tmp_path / f"demo_{name}"
    shutil.copy(ROOT / "config" / name, path)
    return path


@pytest.fixture
def params_file(tmp_path):
    """A copy of the default parameters at a path unique to the test, to find its children."""
    return _params_copy(tmp_path, "ffm_dynamics.yaml")


def _on_a_terminal(args, timeout):
    """Run ``args`` (in the repository) with its output on an 80-column pseudo-terminal,
    where the live view is the panel redrawn in place; return its exit status and what it
    printed, the cursor movements and line erasures taken out."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    proc = subprocess.Popen(args, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=slave,
                            stderr=slave, start_new_session=True)
    os.close(slave)
    chunks = []
    deadline = time.monotonic() + timeout  # only a hang
    try:
        while time.monotonic() < deadline:
            if not select.select([master], [], [], 1.0)[0]:
                continue
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the last writer has closed the terminal
                break
            if not chunk:
                break
            chunks.append(chunk)
        status = proc.wait(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        os.close(master)
    text = b"".join(chunks).decode(errors="replace").replace("\r", "")
    return status, re.sub(r"\x1b\[\d*[A-Za-z]", "", text)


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


def test_make_demo_baxter_shows_a_row_per_arm_in_the_panel_and_writes_plots(tmp_path):
    """``make demo ROBOT=baxter`` on a terminal: the 80-column panel with a row for each
    gripper (block and held sigma_min, the one that limits sigma_G marked), the plots, a
    clean end."""
    out = tmp_path / "plots"
    params = _params_copy(tmp_path, "baxter.yaml")
    # Long enough for the node's first answers on a machine 2.6x slower and loaded (4.4 s
    # into the run beside a test suite here); what the panel shows needs no more.
    status, text = _on_a_terminal(
        ["make", "--no-print-directory", "demo", "ROBOT=baxter", "DEMO_SECONDS=15",
         f"DEMO_OUTPUT={out}", f"DEMO_PARAMS={params}"], timeout=300)
    assert status == 0, text
    lines = text.splitlines()
    rows = {name: [line for line in lines if re.fullmatch(
        rf"{name} +\d+\.\d{{5}} +\d+\.\d{{5}}( <- limits sigma_G)?", line)]
        for name in ("left_gripper", "right_gripper")}
    assert all(rows.values()), text
    assert len(rows["left_gripper"]) == len(rows["right_gripper"])  # a row each per drawing
    assert any(line.endswith("<- limits sigma_G") for row in rows.values() for line in row)
    panel = [line for line in lines if line.startswith(
        ("ffm_dynamics demo", "sigma_G ", "thresholds ", "end effector", "left_gripper",
         "right_gripper"))]
    assert max(len(line) for line in panel) <= 80, text
    assert "ticks/s" in text and re.search(r"\d+ ticks, tiers seen: ", text), text
    for name in ("conditioning.png", "self_motion.png"):
        assert (out / name).stat().st_size > 10_000
    assert not _children_of(str(params))


def test_ctrl_c_stops_the_demo_and_its_nodes(tmp_path, params_file):
    demo = Process(["python", "-m", "ffm_dynamics.demos.demo", "--seconds", "120", "--output",
                    str(tmp_path / "plots"), "--params-file", str(params_file)])
    try:
        deadline = time.monotonic() + 120  # only a hang: start-up of both nodes, loaded
        # A second of outputs counted (a rate above 0): whole ticks to plot have arrived, which
        # the first Conditioning alone does not promise.
        while not re.search(r"\s[1-9]\d* ticks/s  sigma_G", demo.output):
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

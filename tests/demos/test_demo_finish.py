# SPDX-License-Identifier: Apache-2.0
"""The end of `make demo`, in-process: its plots are of the ticks whose three outputs arrived;
a run the user stops before any arrived ends with status 0 and no plots (a Ctrl-C right after
the first Conditioning once ended in an IndexError), one that ran its time without, status 1.

The outputs are real messages handed to the demo's Monitor as its subscriptions would.
"""

import numpy as np
import pytest
import rclpy

from ffm_dynamics.demos.demo import Monitor, finish
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics_msgs.msg import Conditioning, Matrix, ReducedDynamics, SelfMotion

JOINTS = [f"joint{i}" for i in range(1, 8)]
T0 = 1_000_000_000  # [ns]
PERIOD = 1_000_000  # [ns] 1 kHz


@pytest.fixture
def monitor():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("demo_finish_test", context=context)
    try:
        yield Monitor(node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _conditioning(k):
    msg = Conditioning()
    msg.header.stamp = stamp_from_ns(T0 + k * PERIOD)
    msg.sigma_g, msg.sigma_min_j, msg.sigma_c2, msg.sigma_c3 = 0.2 - 0.01 * k, 0.3, 0.04, 0.01
    msg.tier = Conditioning.TIER_EXACT
    msg.ee_frames, msg.ee_sigma_block, msg.ee_sigma_held = ["hand"], [0.3], [0.25]
    return msg


def _self_motion(k):
    msg = SelfMotion()
    msg.header.stamp = stamp_from_ns(T0 + k * PERIOD)
    msg.joint_names, msg.r = JOINTS, 1
    basis = np.zeros(len(JOINTS))
    basis[k % len(JOINTS)] = 1.0
    msg.n_hat = Matrix(rows=len(JOINTS), cols=1, data=basis.tolist())
    return msg


def _reduced(k):
    msg = ReducedDynamics()
    msg.header.stamp = stamp_from_ns(T0 + k * PERIOD)
    msg.zeta = [0.1 * k]
    return msg


def test_the_plots_are_of_the_ticks_whose_three_outputs_arrived(monitor, tmp_path):
    for k in range(3):
        monitor._conditioning(_conditioning(k))
        monitor._self_motion(_self_motion(k))
    monitor._conditioning(_conditioning(3))  # its other outputs never came
    monitor._reduced(_reduced(0))
    monitor._reduced(_reduced(2))
    assert monitor.complete_stamps() == [T0, T0 + 2 * PERIOD]
    assert finish(monitor, interrupted=True, output=tmp_path) == 0
    for name in ("conditioning.png", "self_motion.png"):
        assert (tmp_path / name).stat().st_size > 0


@pytest.mark.parametrize("interrupted", [True, False])
def test_a_run_without_a_whole_tick_writes_no_plots(monitor, tmp_path, capsys, interrupted):
    monitor._conditioning(_conditioning(0))
    monitor._self_motion(_self_motion(0))  # the Ctrl-C came before its ReducedDynamics
    assert monitor.complete_stamps() == []
    assert finish(monitor, interrupted=interrupted, output=tmp_path) == (0 if interrupted else 1)
    printed = capsys.readouterr()
    assert "published no tick whose three outputs all arrived" in (
        printed.out if interrupted else printed.err)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("interrupted", [True, False])
def test_a_run_stopped_before_the_node_published_ends_as_the_user_asked(
        tmp_path, capsys, interrupted):
    assert finish(None, interrupted=interrupted, output=tmp_path) == (0 if interrupted else 1)
    printed = capsys.readouterr()
    assert "published nothing" in (printed.out if interrupted else printed.err)
    assert not list(tmp_path.iterdir())

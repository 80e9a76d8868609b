# SPDX-License-Identifier: Apache-2.0
"""Bad parameters stop start-up with one line naming them; run-time changes are validated."""

import os
import time

import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from ffm_dynamics.ros.realtime import CPU_DMA_LATENCY
from helpers.node_driver import PROBE_JOINTS, PROBE_Q, PROBE_V, NodeDriver, dynamics_node_command
from helpers.processes import Process, may_use_sched_fifo
from helpers.robot_io import joint_state, odometry

BAD = [
    (["-p", "sigma_c3:=0.5"], "'sigma_c2'", "sigma_c3"),
    (["-p", "lambda_j:=0.0"], "'lambda_j'", "> 0"),
    (["-p", "lambda_j:=-1.0"], "'lambda_j'", "out of range"),
    (["-p", "robot:=r2d2"], "'robot'", "panda"),
    (["-p", "ee_frames:=[no_such_frame]"], "'ee_frames'", "panda_hand_tcp"),
    (["-p", "ee_frames:=[default, panda_link7]"], "'ee_frames'", "[default] alone"),
    (["-p", "locked_joints:=[no_such_joint]"], "'locked_joints'", "panda_joint1"),
    (["-p", "urdf_path:=/nonexistent.urdf"], "'urdf_path'", "not found"),
    (["-p", "tick_mode:=sometimes"], "'tick_mode'", "timer"),
    (["-p", "executor:=fastest"], "'executor'", "single_threaded"),
    (["-p", "base_inertia:=[1.0, 2.0]"], "'base_inertia'", "3 (diagonal)"),
    (["-p", "sigma_c2:=1"], "'sigma_c2'", "DOUBLE"),
    (["-p", "stale_timeout:=0.0"], "'stale_timeout'", "out of range"),
    (["-p", "thread_priority:=120"], "'thread_priority'", "out of range"),
    (["-p", "cpu_dma_latency:=-2"], "'cpu_dma_latency'", "out of range"),
]


@pytest.mark.parametrize("args, name, allowed", BAD, ids=[b[0][1] for b in BAD])
def test_bad_parameter_fails_start_up_with_its_name(args, name, allowed):
    process = Process(dynamics_node_command(*args))
    code = process.wait(timeout=60)
    lines = [line for line in process.output.splitlines() if "parameter" in line]
    assert code != 0, process.output
    assert len(lines) == 1, process.output
    assert name in lines[0] and allowed in lines[0], lines[0]
    assert "Traceback" not in process.output


def test_an_empty_list_is_refused_with_the_sentinel_to_use():
    """Rclpy leaves a parameter given as [] unset (without a params file setting it, which
    would win), so the node would run on an unset parameter: it refuses it by name."""
    process = Process(dynamics_node_command()[:2] + ["-p", "locked_joints:=[]"])
    assert process.wait(timeout=60) == 2, process.output
    lines = process.output.strip().splitlines()
    assert len(lines) == 1 and "'locked_joints'" in lines[0], process.output
    assert "[none] locks none" in lines[0]


def test_thresholds_change_at_run_time_validated_as_at_start_up():
    driver = NodeDriver()
    try:
        client = AsyncParameterClient(driver.listener.node, "/ffm_dynamics")
        assert client.wait_for_services(timeout_sec=20.0)

        def set_parameters(**values):
            future = client.set_parameters(
                [Parameter(name, value=value) for name, value in values.items()])
            driver.listener.spin_until(future.done, 20.0, "set_parameters")
            return future.result().results

        refused = set_parameters(sigma_c3=0.5)[0]
        assert not refused.successful
        assert "'sigma_c2'" in refused.reason and "sigma_c3 = 0.5" in refused.reason
        assert set_parameters(sigma_c2=0.06)[0].successful
        q, v = PROBE_Q, PROBE_V
        ns = 2_000_000_000
        driver.base(odometry(q, v, ns))
        out = driver.tick(joint_state(PROBE_JOINTS, q, v, ns))
        assert out["conditioning"].sigma_c2 == 0.06
        assert out["conditioning"].sigma_c3 == 0.01  # the refused change left no trace
    finally:
        driver.close()


def test_timer_mode_ticks_at_its_rate_on_the_latest_joint_state():
    # In timer mode the joint state's age counts: the probe is stamped now, before the node
    # starts, so its age at the node is the node's start-up (~5 s on a loaded two-core machine,
    # more on a slower one): 600 s, which only a hung start-up exceeds.
    driver = NodeDriver("-p", "tick_mode:=timer", "-p", "tick_rate:=50.0",
                        "-p", "stale_timeout:=600.0", probe_ns=time.time_ns())
    try:
        ns = time.time_ns()
        driver.base(odometry(PROBE_Q, PROBE_V, ns))
        driver.joint_pub.publish(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, ns))
        stamp = divmod(ns, 10**9)

        def repeats():
            return sum((m.header.stamp.sec, m.header.stamp.nanosec) == stamp
                       for m in driver.outputs("conditioning"))
        # Several ticks from one joint state: the timer, not the input, sets the pace.
        driver.listener.spin_until(lambda: repeats() >= 5, 20.0, "5 timer ticks")
    finally:
        driver.close()


def _tuning_of_running_node(key, inspect, *ros_args):
    """Start the node with ``ros_args``; return its ``/diagnostics`` value under ``key`` and
    ``inspect(pid)``, both taken while it runs."""
    driver = NodeDriver(*ros_args, "-p", "diagnostics_period:=0.2")
    try:
        status = driver.diagnostics_after(0)
        return ({kv.key: kv.value for kv in status.values}[key],
                inspect(driver.process.popen.pid))
    finally:
        driver.close()


def _thread_policies(pid):
    threads = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    return ({os.sched_getscheduler(t) for t in threads},
            {os.sched_getparam(t).sched_priority for t in threads})


def _open_files(pid):
    return [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]


def test_thread_priority_puts_every_thread_under_sched_fifo_or_says_why_not():
    scheduling, (policies, priorities) = _tuning_of_running_node(
        "scheduling", _thread_policies, "-p", "thread_priority:=7")
    if may_use_sched_fifo():
        assert scheduling == "SCHED_FIFO 7"
        assert policies == {os.SCHED_FIFO} and priorities == {7}, (policies, priorities)
    else:
        assert scheduling.startswith("normal (thread_priority 7: SCHED_FIFO 7 refused")
        assert policies == {os.SCHED_OTHER}


def test_cpu_dma_latency_is_held_while_the_node_runs_or_says_why_not():
    latency, held = _tuning_of_running_node("cpu_dma_latency", _open_files,
                                            "-p", "cpu_dma_latency:=0")
    if os.access(CPU_DMA_LATENCY, os.W_OK):
        assert latency == "0 us"
        assert CPU_DMA_LATENCY in held
    else:
        assert latency.startswith(f"no request (cpu_dma_latency 0: {CPU_DMA_LATENCY} refused")
        assert CPU_DMA_LATENCY not in held


def test_by_default_the_node_makes_no_cpu_latency_request():
    latency, held = _tuning_of_running_node("cpu_dma_latency", _open_files)
    assert latency == "no request"
    assert CPU_DMA_LATENCY not in held

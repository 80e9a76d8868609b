# SPDX-License-Identifier: Apache-2.0
"""Over DDS, the node in its own process: start-up without noise, and no tick that ends it.

- A joint state before the first base state is not a wrong input: the node logs "waiting for
  base_state" once, reports it in /diagnostics until the first base state, and counts no
  rejection for it.
- A LAPACK routine failing inside a tick (its ``info`` != 0, which the core raises as
  ``LinAlgError``) is counted as ``rejected.numerical_failure``, and the next input is served.
"""

import math
import sys
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from helpers.listener import Listener
from helpers.node_driver import (
    CONFIG,
    PROBE_JOINTS,
    PROBE_Q,
    PROBE_V,
    RELIABLE,
    NodeDriver,
    dynamics_node_command,
)
from helpers.processes import Process
from helpers.robot_io import joint_state, odometry

FAILING_LAPACK = Path(__file__).resolve().parents[1] / "helpers" / "failing_lapack.py"
MS = 1_000_000
TIMEOUT = 60.0  # [s] discovery and start-up: only a hang (~5 s on a loaded two-core machine)


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def test_joint_states_before_the_first_base_state_are_waited_for_not_rejected():
    process = Process(dynamics_node_command("-p", "diagnostics_period:=0.2"))
    listener = Listener("waiting_for_base_test")
    try:
        listener.subscribe("/diagnostics", DiagnosticArray)
        joints = listener.publisher("joint_states", JointState, RELIABLE)
        base = listener.publisher("base_state", Odometry, RELIABLE)
        listener.wait_for_subscribers(joints, timeout=TIMEOUT)
        listener.wait_for_subscribers(base, timeout=TIMEOUT)
        ns = 2_000_000_000

        def waiting_after_joint_states():
            nonlocal ns
            ns += MS
            joints.publish(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, ns))
            reports = listener.messages["/diagnostics"]
            return reports and int(_values(reports[-1].status[0]).get(
                "joint_states_before_base_state", 0)) >= 3
        listener.spin_until(waiting_after_joint_states, TIMEOUT, "joint states while waiting")
        status = listener.messages["/diagnostics"][-1].status[0]
        assert status.level == DiagnosticStatus.WARN, status
        assert status.message == "waiting for base_state"
        values = _values(status)
        assert values["rejected_total"] == "0" and values["waiting_for"] == "base_state"
        assert not any(key.startswith("rejected.") for key in values), values

        count = len(listener.messages["/diagnostics"])
        base.publish(odometry(PROBE_Q, PROBE_V, ns))
        joints.publish(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, ns + MS))

        def served():
            reports = listener.messages["/diagnostics"][count:]
            return reports and _values(reports[-1].status[0])["ticks"] != "0"
        listener.spin_until(served, TIMEOUT, "a tick after the first base state")
        values = _values(listener.messages["/diagnostics"][-1].status[0])
        assert values["waiting_for"] == "nothing" and values["rejected_total"] == "0"
    finally:
        listener.close()
        process.stop()
    log = process.output
    assert log.count("waiting for base_state") == 1, log
    assert "[INFO]" in next(line for line in log.splitlines() if "waiting for" in line)
    assert "rejected" not in log, log


def test_a_failing_lapack_routine_is_counted_and_the_next_input_served(tmp_path):
    trigger = tmp_path / "fail_lapack"
    command = [sys.executable, str(FAILING_LAPACK), str(trigger),
               "ffm_dynamics.nodes.dynamics_node", "--ros-args", "--params-file", str(CONFIG),
               "-p", "diagnostics_period:=0.2", "-p", "backlog:=all"]
    # backlog all: the three joint states below are sent at once, and a node slower than this
    # loop (a loaded machine) would otherwise shed two of them for the newest and count one.
    driver = NodeDriver(command=command)
    try:
        ns = 3_000_000_000
        trigger.touch()
        for k in range(3):  # each tick fails; the node must stay up and count each
            ns += MS
            driver.base(odometry(PROBE_Q, PROBE_V, ns))
            driver.joint_pub.publish(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, ns))

        def failures():
            reports = driver.listener.messages["/diagnostics"]
            return int(_values(reports[-1].status[0]).get("rejected.numerical_failure", 0)) \
                if reports else 0
        driver.listener.spin_until(lambda: failures() >= 3, TIMEOUT,
                                   "rejected.numerical_failure to reach 3")
        trigger.unlink()
        ns += MS
        driver.base(odometry(PROBE_Q, PROBE_V, ns))
        out = driver.tick(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, ns))
        assert math.isfinite(out["conditioning"].sigma_g)
        assert driver.process.popen.poll() is None
    finally:
        driver.close()
    log = driver.process.output
    assert "LinAlgError" in log and "Traceback" not in log, log
    # Logged with throttling: three failures within the throttle period, one line.
    assert log.count("tick failed") == 1, log


def test_sim_node_reports_a_numerical_failure_as_such_not_as_a_bad_parameter(tmp_path):
    trigger = tmp_path / "fail_lapack"
    trigger.touch()
    process = Process([sys.executable, str(FAILING_LAPACK), str(trigger),
                       "ffm_dynamics.nodes.sim_node", "--ros-args", "-p", "real_time:=false"])
    code = process.wait(timeout=60)
    log = process.output
    assert code != 0, log
    assert "sim_node: numerical failure planning the pass" in log, log
    assert "parameter" not in log and "Traceback" not in log, log


def test_sim_node_keeps_running_through_a_failing_step(tmp_path):
    trigger = tmp_path / "fail_lapack"
    listener = Listener("sim_failing_step_test")
    listener.subscribe("joint_states", JointState)
    process = Process([sys.executable, str(FAILING_LAPACK), str(trigger),
                       "ffm_dynamics.nodes.sim_node", "--ros-args", "-p", "publish_rate:=200.0"])
    try:
        listener.wait_for("joint_states", 5, timeout=60.0)
        trigger.touch()
        listener.spin_until(lambda: "simulation step failed" in process.output, TIMEOUT,
                            "the logged failure")
        trigger.unlink()
        count = len(listener.messages["joint_states"])
        listener.wait_for("joint_states", count + 20, timeout=TIMEOUT)
        assert process.popen.poll() is None, process.output
    finally:
        listener.close()
        code = process.stop()
    assert code == 0, process.output
    assert "LinAlgError: Singular matrix" in process.output
    assert "Traceback" not in process.output

# SPDX-License-Identifier: Apache-2.0
"""Start-up without surprise: what ROS would ignore in silence is logged as a warning.

Each node runs in its own process; its log is read back. An unknown name in the node's own
section of a parameter file gets one WARN with the closest declared name and the node still
starts (names in ``/**`` of the shared file are the other nodes' and are not warned about).
A ``robot_description_topic`` with no publisher is warned about again and again, naming the
topic, until a description arrives. Joint states that queued while the model was built are
shed without an overload warning.
"""

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from ffm_dynamics.core.robot import example_urdf
from ffm_dynamics.ros.robot_description import ROBOT_DESCRIPTION_QOS, WAITING_WARN_PERIOD
from ffm_dynamics_msgs.msg import Conditioning
from helpers.listener import Listener
from helpers.node_driver import (
    CONFIG,
    PROBE_JOINTS,
    PROBE_NS,
    PROBE_Q,
    PROBE_V,
    RELIABLE,
    dynamics_node_command,
)
from helpers.processes import Process, python_module
from helpers.robot_io import joint_state, odometry

TIMEOUT = 90.0  # [s] start-up of a node process (imports, model, the sim's planning), busy VM


def _wait_for_lines(process, text, count=1, timeout=TIMEOUT):
    """The lines of the process's log holding ``text``, once there are ``count``."""
    deadline = time.monotonic() + timeout
    while True:
        lines = [line for line in process.output.splitlines() if text in line]
        if len(lines) >= count:
            return lines
        assert process.popen.poll() is None, process.output
        assert time.monotonic() < deadline, f"no {count} lines {text!r}:\n{process.output}"
        time.sleep(0.1)


# node, its command, the section, a typo, the name it is close to, a line of its start-up.
NODES = {
    "dynamics_node": (dynamics_node_command, "ffm_dynamics", "sigma_c22", "sigma_c2",
                      "arm joints"),
    "sim_node": (lambda *a: python_module("ffm_dynamics.nodes.sim_node", "--ros-args",
                                          "--params-file", CONFIG, *a),
                 "sim_node", "publish_rat", "publish_rate", "simulating"),
    "coordinated_controller": (lambda *a: python_module(
        "ffm_dynamics.nodes.controller_node", "--ros-args", "--params-file", CONFIG, *a),
        "coordinated_controller", "k_bsae", "k_base", "gains"),
}


@pytest.mark.parametrize("node", NODES)
def test_an_unknown_name_in_the_nodes_section_is_one_warning_with_the_closest(node, tmp_path):
    command, section, typo, closest, started = NODES[node]
    path = tmp_path / "typo.yaml"
    path.write_text(f"{section}:\n  ros__parameters:\n    {typo}: 1.0\n")
    process = Process(command("--params-file", str(path)))
    try:
        _wait_for_lines(process, started)
        warnings = _wait_for_lines(process, "unknown parameter")
        assert process.popen.poll() is None, process.output  # started all the same
    finally:
        process.stop()
    assert len(warnings) == 1, process.output
    assert "WARN" in warnings[0] and f"'{typo}'" in warnings[0], warnings
    assert f"did you mean '{closest}'?" in warnings[0] and str(path) in warnings[0], warnings


def test_a_description_topic_without_publisher_is_warned_about_until_one_arrives():
    topic = "/no_description_yet"
    process = Process(dynamics_node_command("-p", f"robot_description_topic:={topic}"))
    listener = Listener("description_late")
    try:
        warnings = _wait_for_lines(process, f"no robot_description on {topic}", count=2,
                                   timeout=TIMEOUT + 4 * WAITING_WARN_PERIOD)
        assert all("WARN" in line for line in warnings), warnings
        listener.subscribe("/diagnostics", DiagnosticArray)
        publisher = listener.node.create_publisher(String, topic, ROBOT_DESCRIPTION_QOS)
        publisher.publish(String(data=example_urdf("panda").read_text()))
        _wait_for_lines(process, "model built")
        after = len(_wait_for_lines(process, f"no robot_description on {topic}"))
        # The node's own /diagnostics stamps show two warning periods gone by since.
        listener.clear()
        first = listener.wait_for("/diagnostics", timeout=TIMEOUT)[0].header.stamp.sec

        def two_periods_later():
            stamps = [m.header.stamp.sec for m in listener.messages["/diagnostics"]]
            return stamps and stamps[-1] >= first + 2 * WAITING_WARN_PERIOD + 1

        listener.spin_until(two_periods_later, TIMEOUT + 4 * WAITING_WARN_PERIOD,
                            "/diagnostics two warning periods on")
        assert len(_wait_for_lines(process, f"no robot_description on {topic}")) == after
    finally:
        listener.close()
        process.stop()


def test_joint_states_that_came_while_the_model_was_built_are_shed_without_a_warning():
    """A publisher already running when the node builds its model (here from a description
    published while joint states stream at 200 Hz): what queued meanwhile is a start-up
    backlog, shed for the newest with an INFO, not an "overloaded" WARN."""
    topic = "/description_while_streaming"
    process = Process(dynamics_node_command("-p", f"robot_description_topic:={topic}"))
    listener = Listener("description_while_streaming")
    try:
        listener.subscribe("/ffm_dynamics/conditioning", Conditioning)
        joints = listener.publisher("joint_states", JointState, RELIABLE)
        base = listener.publisher("base_state", Odometry, RELIABLE)
        description = listener.node.create_publisher(String, topic, ROBOT_DESCRIPTION_QOS)
        listener.wait_for_subscribers(joints, timeout=TIMEOUT)
        listener.wait_for_subscribers(base, timeout=TIMEOUT)
        _wait_for_lines(process, f"waiting for robot_description on {topic}")
        stamp_ns, published = PROBE_NS, False
        deadline = time.monotonic() + TIMEOUT

        def served():
            return len(listener.messages["/ffm_dynamics/conditioning"]) >= 50
        while not served():
            assert time.monotonic() < deadline, process.output
            stamp_ns += 5_000_000
            base.publish(odometry(PROBE_Q, PROBE_V, stamp_ns))
            joints.publish(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, stamp_ns))
            if not published and stamp_ns >= PROBE_NS + 100_000_000:
                description.publish(String(data=example_urdf("panda").read_text()))
                published = True
            listener.executor.spin_once(timeout_sec=0.005)
    finally:
        listener.close()
        process.stop()
    lines = process.output.splitlines()
    backlog = [i for i, line in enumerate(lines) if "came while the model was built" in line]
    assert backlog and "INFO" in lines[backlog[0]], process.output
    assert not any("overloaded" in line for line in lines[:backlog[0] + 1]), process.output

# SPDX-License-Identifier: Apache-2.0
"""A user's QoS overrides of the dynamics node's topics, over DDS with the node in its own
process: given in a parameter file, they reach the topics they name (as DDS reports their
endpoints and as the node's read-only parameters say), the other topics keep the node's own
choice, the node serves as before, and an override rclpy does not declare is warned about.
A value not allowed: tests/nodes/test_cli_errors.py; in-process: tests/ros/test_qos_overrides.py.
"""

import pytest
import yaml
from rcl_interfaces.srv import GetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy

from helpers.node_driver import PROBE_JOINTS, PROBE_Q, PROBE_V, NodeDriver
from helpers.robot_io import joint_state, odometry

pytest.importorskip("ffm_dynamics_msgs", reason="needs the built workspace (make build)")

BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
SELF_MOTION = "qos_overrides./ffm_dynamics/self_motion.publisher."
CONDITIONING = "qos_overrides./ffm_dynamics/conditioning.publisher."
JOINT_STATES = "qos_overrides./joint_states.subscription."
# Not among the policies rclpy declares an override for (history, depth, reliability).
UNDECLARED = CONDITIONING + "durability"


@pytest.fixture
def driver(tmp_path):
    overrides = {"/ffm_dynamics/self_motion": {"publisher": {"reliability": "best_effort",
                                                             "depth": 7}},
                 "/joint_states": {"subscription": {"depth": 50}},
                 "/ffm_dynamics/conditioning": {"publisher": {"durability": "transient_local"}}}
    path = tmp_path / "qos.yaml"
    path.write_text(yaml.safe_dump({"/ffm_dynamics": {"ros__parameters": {
        "qos_overrides": overrides}}}))
    # Best effort here too: a reliable subscription does not match a best-effort publisher.
    driver = NodeDriver("--params-file", str(path), output_qos={"self_motion": BEST_EFFORT})
    yield driver
    driver.close()


def test_overrides_reach_the_topics_they_name_and_the_node_serves(driver):
    node = driver.listener.node
    reliability = {name: {info.qos_profile.reliability
                          for info in node.get_publishers_info_by_topic(topic)}
                   for name, topic in driver.topics.items()}
    assert reliability == {"self_motion": {ReliabilityPolicy.BEST_EFFORT},
                           "conditioning": {ReliabilityPolicy.RELIABLE},
                           "reduced_dynamics": {ReliabilityPolicy.RELIABLE}}
    names = [SELF_MOTION + "depth", SELF_MOTION + "reliability", JOINT_STATES + "depth",
             JOINT_STATES + "reliability", CONDITIONING + "depth"]
    client = node.create_client(GetParameters, "/ffm_dynamics/get_parameters")
    values = driver.listener.call(client, GetParameters.Request(names=names), timeout=30.0).values
    assert [values[0].integer_value, values[1].string_value, values[2].integer_value,
            values[3].string_value, values[4].integer_value] == [7, "best_effort", 50,
                                                                 "best_effort", 100]
    # The node ticks and each output, the best-effort one too, carries the joint state's stamp.
    stamp_ns = driver.probe_ns + 10_000_000
    driver.base(odometry(PROBE_Q, PROBE_V, stamp_ns))
    outputs = driver.tick(joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, stamp_ns))
    assert outputs["self_motion"].header.stamp == outputs["conditioning"].header.stamp
    warnings = [line for line in driver.process.output.splitlines() if UNDECLARED in line]
    assert len(warnings) == 1 and "WARN" in warnings[0] and "ignored" in warnings[0], warnings

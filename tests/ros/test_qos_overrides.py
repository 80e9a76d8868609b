# SPDX-License-Identifier: Apache-2.0
"""Topics whose QoS a user overrides (:mod:`ffm_dynamics.ros.qos_overrides`), in-process: the
overrides reach the topic they name and no other, and a value that is not allowed is one
ParameterError naming the override and what is allowed. The nodes' topics over DDS:
tests/nodes/test_node_qos_overrides.py."""

import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ffm_dynamics.core.errors import ParameterError
from ffm_dynamics.ros import qos_overrides

PROFILE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def make_node():
    """A node of its own context given ``overrides`` ({name: value}), destroyed after."""
    made = []

    def make(overrides=None, name="ffm_qos_overrides_test"):
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node(name, context=context, parameter_overrides=[
            Parameter(key, value=value) for key, value in (overrides or {}).items()])
        made.append((node, context))
        return node
    yield make
    for node, context in made:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_an_override_reaches_its_topic_only_and_leaves_the_given_profile(make_node):
    node = make_node({"qos_overrides./ffm_qos_overrides_test/a.publisher.depth": 7,
                      "qos_overrides./ffm_qos_overrides_test/a.publisher.reliability":
                          "best_effort",
                      "qos_overrides./b.subscription.history": "keep_all"})
    a = qos_overrides.publisher(node, String, "~/a", PROFILE)
    other = qos_overrides.publisher(node, String, "~/other", PROFILE)
    b = qos_overrides.subscription(node, String, "b", lambda msg: None, PROFILE)
    assert (a.qos_profile.depth, a.qos_profile.reliability) == (7, ReliabilityPolicy.BEST_EFFORT)
    assert other.qos_profile == PROFILE
    assert b.qos_profile.history == HistoryPolicy.KEEP_ALL
    assert b.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert PROFILE == QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    # Declared read-only, with the node's own choice where nothing overrides it.
    assert node.get_parameter("qos_overrides./ffm_qos_overrides_test/other.publisher.depth"
                              ).value == 100
    described = node.describe_parameter("qos_overrides./ffm_qos_overrides_test/a.publisher.depth")
    assert described.read_only


@pytest.mark.parametrize(("policy", "value", "said", "named"), [
    ("reliability", "sometimes", "`sometimes`", ""),
    ("history", "keep_most", "`keep_most`", ""),
    ("depth", 0, "depth 0 with keep_last keeps nothing", ""),
    # A wrong type is named by rclpy: the one parameter.
    ("depth", "five", "expecting type 'INTEGER'", ".depth"),
])
def test_a_value_not_allowed_is_one_parameter_error_naming_the_override(make_node, policy,
                                                                        value, said, named):
    node = make_node({f"qos_overrides./joint_states.subscription.{policy}": value})
    with pytest.raises(ParameterError) as raised:
        qos_overrides.subscription(node, String, "joint_states", lambda msg: None, PROFILE)
    message = str(raised.value)
    name = "qos_overrides./joint_states.subscription" + named
    assert message.startswith(f"parameter '{name}': ") and raised.value.name == name
    assert said in message and qos_overrides.ALLOWED in message and "\n" not in message

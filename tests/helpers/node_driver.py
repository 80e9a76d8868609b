# SPDX-License-Identifier: Apache-2.0
"""Drive a dynamics node running in its own process, over DDS, one tick at a time."""

import os
import time
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion
from helpers.listener import RELIABLE_DEEP, Listener
from helpers.processes import Process
from helpers.robot_io import joint_state, odometry

CONFIG = Path(__file__).resolve().parents[2] / "config" / "ffm_dynamics.yaml"
OUTPUTS = {"conditioning": Conditioning, "self_motion": SelfMotion,
           "reduced_dynamics": ReducedDynamics}
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

# The probe: a panda state well inside the exact tier, stamped at 1 s, before every test stamp.
PROBE_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PROBE_Q = np.array([0, 0, 0, 0, 0, 0, 1, 0, 0, 0, -1.5, 0, 1.5, 0.8], dtype=float)
PROBE_V = np.zeros(13)
PROBE_NS = 1_000_000_000
# [s] start-up and discovery: only catches a hang (the node is up in ~5 s on a loaded two-core
# machine, 2.6x that on a slower one).
START_TIMEOUT = 60.0


def dynamics_node_command(*ros_args):
    """What ``ros2 run ffm_dynamics dynamics_node --ros-args ...`` runs: the console script."""
    script = Path(get_package_prefix("ffm_dynamics")) / "lib" / "ffm_dynamics" / "dynamics_node"
    return [str(script), "--ros-args", "--params-file", str(CONFIG), *ros_args]


class NodeDriver:
    """A dynamics node process and a test-side node that feeds it and listens to it.

    The constructor returns once the node has answered a probe state (see ``_handshake``).
    """

    def __init__(self, *ros_args, node_ns="/ffm_dynamics", joint_topic="joint_states",
                 base_topic="base_state", probe_ns=PROBE_NS, command=None,
                 probe=(PROBE_JOINTS, PROBE_Q, PROBE_V), output_qos=None):
        """``command``: the node's command line, if not ``dynamics_node_command(*ros_args)``;
        ``probe``: ``(joint names, q, v)`` of the probe state, for a robot other than the
        panda; ``output_qos``: {output name: QoS} of this side's subscriptions where not the
        listener's reliable default (an output the node publishes best effort)."""
        self.probe_ns = probe_ns
        self.probe = probe
        self.process = Process(command or dynamics_node_command(*ros_args))
        self.listener = Listener(f"ffm_test_driver_{os.getpid()}")
        self.topics = {name: f"{node_ns}/{name}" for name in OUTPUTS}
        for name, msg_type in OUTPUTS.items():
            self.listener.subscribe(self.topics[name], msg_type,
                                    (output_qos or {}).get(name, RELIABLE_DEEP))
        self.listener.subscribe("/diagnostics", DiagnosticArray)
        self.joint_pub = self.listener.publisher(joint_topic, JointState, RELIABLE)
        self.base_pub = self.listener.publisher(base_topic, Odometry, RELIABLE)
        try:
            self.listener.wait_for_subscribers(self.joint_pub, timeout=START_TIMEOUT)
            self.listener.wait_for_subscribers(self.base_pub, timeout=START_TIMEOUT)
            for topic in self.topics.values():
                self.listener.wait_for_publishers(topic, timeout=START_TIMEOUT)
            self._handshake()
        except TimeoutError:
            self.close()
            raise

    def _handshake(self, timeout=START_TIMEOUT):
        """Send the probe state until the node answered it on all three outputs.

        Discovery is complete on the node's side only once a message gets through: the first
        samples of a new match can be lost. Probes (stamped ``probe_ns``) answered are the
        node's first ticks; a test comparing with a core replays ``probe_ticks()`` of them
        first.
        """
        def answered():
            return all(self.outputs(name) for name in OUTPUTS)
        deadline = time.monotonic() + timeout
        while not answered():
            if time.monotonic() > deadline:
                raise TimeoutError("the node never answered the probe state\n"
                                   + self.process.output[-3000:])
            joints, q, v = self.probe
            self.base_pub.publish(odometry(q, v, self.probe_ns))
            self.joint_pub.publish(joint_state(joints, q, v, self.probe_ns))
            try:
                self.listener.spin_until(answered, 0.5, "the probe's answers")
            except TimeoutError:
                pass

    def probe_ticks(self) -> int:
        """How many probe ticks the node made (final once a later tick was answered): the
        ``ticks_in_tier`` of the last probe answer heard. Every probe is the same state, the
        node's first, so all of them are in one tier; the count holds when the first answers
        of the new match were lost on their way here, which counting answers would not."""
        answers = [m for m in self.outputs("conditioning")
                   if (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(self.probe_ns, 10**9)]
        return answers[-1].ticks_in_tier if answers else 0

    def outputs(self, name):
        return self.listener.messages[self.topics[name]]

    def tick(self, joint_msg, timeout=10.0):
        """Publish ``joint_msg``; wait for its three outputs (by stamp); return them (a dict)."""
        counts = {name: len(self.outputs(name)) for name in OUTPUTS}
        stamp = joint_msg.header.stamp
        self.joint_pub.publish(joint_msg)

        def answered(name):
            return any(m.header.stamp == stamp for m in self.outputs(name)[counts[name]:])
        self.listener.spin_until(
            lambda: all(answered(n) for n in OUTPUTS), timeout,
            f"the outputs of the joint state stamped {stamp}\n" + self.process.output[-3000:])
        return {name: next(m for m in self.outputs(name)[counts[name]:]
                           if m.header.stamp == stamp) for name in OUTPUTS}

    def base(self, odom_msg):
        """Publish a base state. Sent before the joint state that needs it, by the same
        participant, it reaches the node first (one receive path, and the node's executor
        serves its base-state subscription before its joint-state one)."""
        self.base_pub.publish(odom_msg)

    def diagnostics_after(self, count_before, timeout=10.0):
        """Wait for a /diagnostics message newer than the first ``count_before``; return it."""
        topic = "/diagnostics"
        self.listener.wait_for(topic, count_before + 1, timeout)
        return self.listener.messages[topic][-1].status[0]

    def close(self):
        self.listener.close()
        return self.process.stop()

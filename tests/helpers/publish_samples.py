# SPDX-License-Identifier: Apache-2.0
"""A process that publishes the sample messages on reliable, transient-local topics until stopped.

Run as ``python -m helpers.publish_samples`` from tests/.
"""

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ffm_dynamics.ros import stopping
from ffm_dynamics.ros.spin import spin_until_stopped
from helpers.samples import SAMPLES

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main():
    stop = stopping.init()
    node = rclpy.create_node("ffm_sample_publisher")
    publishers = [(node.create_publisher(make().__class__, topic, LATCHED), make)
                  for topic, make in SAMPLES.items()]

    def publish():
        for publisher, make in publishers:
            publisher.publish(make())

    publish()
    node.create_timer(0.2, publish)
    try:
        spin_until_stopped(node, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()

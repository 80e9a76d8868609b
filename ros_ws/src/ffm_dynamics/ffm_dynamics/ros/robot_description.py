# SPDX-License-Identifier: Apache-2.0
"""The ``robot_description`` topic: the simulator publishes the URDF it simulates, the
dynamics node may build its model from it.

The topic is ROS's convention for a system's own URDF (``std_msgs/String``, reliable and
transient local, so that a subscriber joining late still gets the latest; in Jazzy the
controller manager reads it from there). What the node does with each description is
:mod:`ffm_dynamics.runtime.description_intake`'s, without ROS.
"""

import time
from collections.abc import Callable
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ffm_dynamics.core.robot import example_urdf
from ffm_dynamics.runtime.description_intake import DescriptionIntake, DescriptionStatus

__all__ = ['ROBOT_DESCRIPTION_QOS', 'ROBOT_DESCRIPTION_TOPIC', 'WAITING_WARN_PERIOD',
           'DescriptionSubscription', 'publish_robot_description', 'urdf_of_parameters']

#: Latched: reliable, transient local, the latest description only.
ROBOT_DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                   history=HistoryPolicy.KEEP_LAST)
ROBOT_DESCRIPTION_TOPIC = '/robot_description'
#: Period of the warning repeated while no description has arrived [s of steady time].
WAITING_WARN_PERIOD = 5.0


def urdf_of_parameters(values: dict) -> str:
    """The URDF XML of the robot that the checked robot parameter ``values`` name
    (``robot_description``, else the file ``urdf_path``, else example-robot-data's
    ``robot``); call once the robot has loaded from them, which checked them."""
    if values['robot_description']:
        return values['robot_description']
    if values['urdf_path']:
        return Path(values['urdf_path']).read_text()
    return example_urdf(values['robot']).read_text()


def publish_robot_description(node: Node, urdf: str):
    """Publish ``urdf`` on ``/robot_description`` (latched); returns the publisher to keep."""
    publisher = node.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, ROBOT_DESCRIPTION_QOS)
    publisher.publish(String(data=urdf))
    return publisher


class DescriptionSubscription:
    """The dynamics node's side: each description on ``topic`` goes to an intake that builds
    with ``build(urdf)``; ``use(model)`` is called with every new model, and every outcome is
    logged (a refusal as a warning with its one-line reason) and kept in ``notes`` (the
    diagnostics' key-values) under ``robot_description``. Until a first description
    arrives, a warning naming the topic is repeated every :data:`WAITING_WARN_PERIOD`
    seconds of steady time (not the node's clock: under ``use_sim_time`` the clock may be
    what is missing too)."""

    def __init__(self, node: Node, topic: str, build: Callable[[str], object],
                 use: Callable[[object], None], notes: dict):
        self.topic = node.resolve_topic_name(topic)
        self.intake = DescriptionIntake(build)
        self._node = node
        self._use = use
        self._notes = notes
        notes['robot_description'] = f'waiting on {self.topic}'
        self.subscription = node.create_subscription(String, topic, self._on_description,
                                                     ROBOT_DESCRIPTION_QOS)
        self._since = time.monotonic()
        self._reminder = node.create_timer(WAITING_WARN_PERIOD, self._remind,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _remind(self):
        waited = time.monotonic() - self._since
        self._node.get_logger().warning(
            f'no robot_description on {self.topic} after {waited:.0f} s: no input is served '
            'until one arrives (is its publisher running, reliable and transient local?)')

    def _on_description(self, msg: String):
        self._reminder.cancel()
        outcome = self.intake.offer(msg.data)
        logger = self._node.get_logger()
        if outcome.status == DescriptionStatus.REFUSED:
            keeps = 'still waiting' if outcome.model is None else 'keeping the model in use'
            logger.warning(f'robot_description on {self.topic} refused ({keeps}): '
                           f'{outcome.reason}')
            self._notes['robot_description'] = (
                f'{self.intake.refused} refused, {keeps}; last: {outcome.reason}')
        elif outcome.status != DescriptionStatus.UNCHANGED:
            self._use(outcome.model)
            what = 'model built' if outcome.status == DescriptionStatus.BUILT else (
                'new description: model rebuilt, core reset')
            logger.info(f'robot_description on {self.topic}: {what}')
            self._notes['robot_description'] = f'in use from {self.topic}' + (
                f' ({self.intake.refused} refused; last: {self.intake.last_refusal})'
                if self.intake.refused else '')

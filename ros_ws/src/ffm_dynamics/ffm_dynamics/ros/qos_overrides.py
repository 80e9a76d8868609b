# SPDX-License-Identifier: Apache-2.0
"""Publishers and subscriptions whose QoS a user may override at start-up.

ROS 2's QoS overrides: for each topic made here, rclpy declares the read-only parameters
``qos_overrides.<topic>.<publisher|subscription>.<history|depth|reliability>`` (``<topic>``
fully qualified, e.g. ``/ffm_dynamics/conditioning``) with the node's own choice as their
values, and a value given in a parameter file or with ``-p`` replaces it before the topic is
made. A value that is not allowed is a :class:`~ffm_dynamics.core.errors.ParameterError`
naming the override and what is allowed (the console scripts make it one line and exit 2).
"""

import warnings
from copy import copy

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.qos_overriding_options import InvalidQosOverridesError, QoSOverridingOptions

from ffm_dynamics.core.errors import ParameterError

from .params import refused

__all__ = ['ALLOWED', 'publisher', 'subscription']

ALLOWED = ('history keep_last or keep_all, depth an integer >= 1 (with keep_last), '
           'reliability reliable or best_effort')
# rclpy's words for an enumeration value it does not know (a RuntimeError of its own).
_UNKNOWN_VALUE = 'Unexpected QoS override'
# rclpy's UserWarning as it sets a depth of 0, which _depth_kept then refuses in one line.
_ZERO_DEPTH = "A zero depth with KEEP_LAST doesn't make sense"


def _depth_kept(qos: QoSProfile) -> SetParametersResult:
    """KEEP_LAST with depth 0 or less keeps nothing (rcl would refuse it without the name)."""
    if qos.history == HistoryPolicy.KEEP_LAST and qos.depth < 1:
        return SetParametersResult(successful=False,
                                   reason=f'depth {qos.depth} with keep_last keeps nothing')
    return SetParametersResult(successful=True)


_OPTIONS = QoSOverridingOptions.with_default_policies(callback=_depth_kept)


def _made(node, kind: str, topic: str, qos: QoSProfile, make):
    """``make(profile, options)``, ``profile`` a copy of ``qos``: rclpy writes the overrides
    into the profile it is given, and a copy keeps them from the other topics and from the
    caller's. An override that is not allowed is raised as a ParameterError."""
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings('ignore', message=_ZERO_DEPTH, category=UserWarning)
            return make(copy(qos), _OPTIONS)
    except ParameterException as exc:
        # A value of the wrong type, named by rclpy: that parameter itself.
        error = refused(exc)
        raise ParameterError(error.name, None, f'{error.reason}; allowed: {ALLOWED}') from None
    except InvalidQosOverridesError as exc:
        # rclpy's words around the reason _depth_kept gave name the topic again.
        detail = str(exc).rpartition('are not valid: ')[2]
    except RuntimeError as exc:
        if not str(exc).startswith(_UNKNOWN_VALUE):
            raise
        detail = str(exc)
    name = f'qos_overrides.{node.resolve_topic_name(topic)}.{kind}'
    raise ParameterError(name, None, f'{detail}; allowed: {ALLOWED}') from None


def publisher(node, msg_type, topic: str, qos: QoSProfile):
    """``node.create_publisher(msg_type, topic, qos)`` with the user's overrides of ``qos``."""
    return _made(node, 'publisher', topic, qos, lambda profile, options: node.create_publisher(
        msg_type, topic, profile, qos_overriding_options=options))


def subscription(node, msg_type, topic: str, callback, qos: QoSProfile, **kwargs):
    """``node.create_subscription(msg_type, topic, callback, qos, **kwargs)`` with the user's
    overrides of ``qos``."""
    return _made(node, 'subscription', topic, qos,
                 lambda profile, options: node.create_subscription(
                     msg_type, topic, callback, profile, qos_overriding_options=options,
                     **kwargs))

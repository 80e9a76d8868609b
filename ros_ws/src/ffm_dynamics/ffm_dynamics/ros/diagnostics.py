# SPDX-License-Identifier: Apache-2.0
"""A :class:`~ffm_dynamics.runtime.health.HealthReport` as a
``diagnostic_msgs/DiagnosticArray``."""

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ffm_dynamics.runtime.health import HealthReport

__all__ = ['diagnostic_array']


def diagnostic_array(report: HealthReport, name: str, hardware_id: str,
                     stamp: Time) -> DiagnosticArray:
    """One status named ``name`` (``hardware_id``: the robot's source), stamped ``stamp``."""
    status = DiagnosticStatus(
        level=bytes((int(report.level),)), name=name, message=report.message,
        hardware_id=hardware_id, values=[KeyValue(key=k, value=v) for k, v in report.values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array

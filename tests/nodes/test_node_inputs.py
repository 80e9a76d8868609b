# SPDX-License-Identifier: Apache-2.0
"""Bad input is rejected, counted by reason, shown in diagnostics; the next good one is served.

Over DDS, one case of each path through the node (a joint state, a base state, raw bytes
that do not decode); every rejection reason of the pairing and the session is tested
in-process in tests/runtime.
"""

import math

import numpy as np
import pinocchio as pin
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import serialize_message

from ffm_dynamics.core import load_robot
from helpers.node_driver import NodeDriver
from helpers.robot_io import joint_state, odometry

T0 = 1_800_000_000_000_000_000
MS = 1_000_000
ROBOT = load_robot("panda")


def _state(q4=-1.5):
    q = pin.neutral(ROBOT.model)
    q[7:] = [0.0, 0.0, 0.0, q4, 0.0, 1.5, 0.8]
    v = np.linspace(-0.3, 0.3, ROBOT.model.nv)
    return q, v


@pytest.fixture(scope="module")
def driver():
    # Diagnostics every 0.2 s so that the tests read counts without waiting long.
    node = NodeDriver("-p", "diagnostics_period:=0.2")
    yield node
    node.close()


class Clock:
    """Stamps that move forward across the module's tests."""

    ns = T0

    @classmethod
    def next(cls, step=MS):
        cls.ns += step
        return cls.ns


def _good_tick(driver, q4=-1.5):
    q, v = _state(q4)
    ns = Clock.next()
    driver.base(odometry(q, v, ns))
    return driver.tick(joint_state(ROBOT.joint_names, q, v, Clock.next()))


def _diagnostic_values(driver):
    status = driver.diagnostics_after(len(driver.listener.messages["/diagnostics"]))
    return status, {kv.key: kv.value for kv in status.values}


def _rejected_count(driver, reason):
    _, values = _diagnostic_values(driver)
    return int(values.get(f"rejected.{reason}", 0))


def _no_output_for(driver, msg, timeout=1.0):
    """Publish ``msg``; the node answers nothing (waited for with a timeout)."""
    before = len(driver.outputs("conditioning"))
    driver.joint_pub.publish(msg)
    with pytest.raises(TimeoutError):
        driver.listener.spin_until(lambda: len(driver.outputs("conditioning")) > before,
                                   timeout, "no output")


def _joint_msg(**changes):
    q, v = _state()
    msg = joint_state(ROBOT.joint_names, q, v, Clock.next())
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


BAD_JOINT_STATES = {
    "joint_state_nan_inf": lambda: _joint_msg(velocity=[0.0, math.inf, 0, 0, 0, 0, 0]),
}


@pytest.mark.parametrize("case", sorted(BAD_JOINT_STATES))
def test_bad_joint_state_is_rejected_and_the_next_good_one_served(driver, case):
    reason = case.removesuffix("_inf")
    _good_tick(driver)
    before = _rejected_count(driver, reason)
    _no_output_for(driver, BAD_JOINT_STATES[case]())
    driver.listener.spin_until(lambda: _rejected_count(driver, reason) > before, 10.0,
                               f"rejected.{reason} to grow")
    out = _good_tick(driver)
    assert all(math.isfinite(x) for x in out["reduced_dynamics"].gamma.data)


def _odom(**changes):
    q, v = _state()
    msg = odometry(q, v, Clock.next())
    o = msg.pose.pose.orientation
    for key, value in changes.items():
        if key == "quaternion":
            o.x, o.y, o.z, o.w = value
        else:
            setattr(msg.pose.pose.position, key, value)
    return msg


BAD_BASE_STATES = {
    "base_state_quaternion_far": lambda: _odom(quaternion=(0.0, 0.0, 0.0, 1.2)),
}


@pytest.mark.parametrize("case", sorted(BAD_BASE_STATES))
def test_bad_base_state_is_rejected_and_the_good_one_kept(driver, case):
    reason = case.removesuffix("_far")
    _good_tick(driver)
    before = _rejected_count(driver, reason)
    driver.base(BAD_BASE_STATES[case]())
    driver.listener.spin_until(lambda: _rejected_count(driver, reason) > before, 10.0,
                               f"rejected.{reason} to grow")
    # The last good base state is still in force: a joint state close to it is served.
    out = _good_tick(driver)
    assert math.isfinite(out["conditioning"].sigma_g)


@pytest.mark.parametrize("what", ["joint_state", "base_state"])
def test_undecodable_bytes_are_rejected_and_the_next_good_message_served(driver, what):
    """A third of a message's CDR, published raw: DDS delivers it, the node must refuse it."""
    reason = f"{what}_malformed"
    _good_tick(driver)
    before = _rejected_count(driver, reason)
    if what == "joint_state":
        raw = serialize_message(_joint_msg())
        _no_output_for(driver, raw[:len(raw) // 3])
    else:
        raw = serialize_message(_odom())
        driver.base_pub.publish(raw[:len(raw) // 3])
    driver.listener.spin_until(lambda: _rejected_count(driver, reason) > before, 10.0,
                               f"rejected.{reason} to grow")
    out = _good_tick(driver)
    assert math.isfinite(out["conditioning"].sigma_g)


def test_diagnostics_report_the_tiers(driver):
    expected = {-1.5: ("EXACT", DiagnosticStatus.OK), -0.2: ("DAMPED", DiagnosticStatus.WARN),
                0.0: ("FROZEN", DiagnosticStatus.ERROR)}
    for q4, (tier, level) in expected.items():
        out = _good_tick(driver, q4)
        assert out["conditioning"].tier == ("EXACT", "DAMPED", "FROZEN").index(tier)

        def reports_tier():
            status, values = _diagnostic_values(driver)
            return values["tier"] == tier and status.level == level
        # A window with a rejection in it reports WARN; the next clean window shows the tier.
        driver.listener.spin_until(reports_tier, 10.0, f"diagnostics reporting {tier}")
        _good_tick(driver, q4)
    _good_tick(driver)


def test_no_input_is_an_error_in_diagnostics(driver):
    def reports_no_input():
        status, _ = _diagnostic_values(driver)
        return status.level == DiagnosticStatus.ERROR and "no joint_states" in status.message
    driver.listener.spin_until(reports_no_input, 10.0, "diagnostics reporting no input")

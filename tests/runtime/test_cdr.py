# SPDX-License-Identifier: Apache-2.0
"""The node reads its inputs from CDR bytes: the same values as from the decoded messages.

Reference serializers: rclpy's (Fast CDR, what the node receives over DDS) and rosbags' (an
independent implementation, which also writes big-endian CDR). Equality is exact: decoding
copies float64 bits, it does no arithmetic.
"""

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from ffm_dynamics.ros.stamps import stamp_from_ns, stamp_to_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cdr import base_state_from_cdr, joint_state_from_cdr
from ffm_dynamics.runtime.inputs import (
    BaseStateInput,
    InputError,
    JointStateInput,
    JointStateReader,
)
from helpers.rosbags_messages import rosbags_joint_state, rosbags_odometry

RNG = np.random.default_rng(7)


def joint_state_from_msg(msg: JointState) -> JointStateInput:
    """The reference reading: the fields of a decoded ``sensor_msgs/JointState``."""
    return JointStateInput(stamp_to_ns(msg.header.stamp), tuple(msg.name),
                           np.asarray(msg.position, dtype=np.float64),
                           np.asarray(msg.velocity, dtype=np.float64))


def base_state_from_msg(msg: Odometry) -> BaseStateInput:
    """The reference reading of a decoded ``nav_msgs/Odometry`` (rclpy's or rosbags')."""
    pose = msg.pose.pose
    p, o = pose.position, pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return BaseStateInput(stamp_to_ns(msg.header.stamp), msg.header.frame_id,
                          np.array((p.x, p.y, p.z)), np.array((o.x, o.y, o.z, o.w)),
                          np.array((lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)))
# Names and frames of every length mod 8 (and non-ASCII), so that each alignment case occurs.
NAMES = ["", "a", "ab", "abc", "abcd", "joint_5", "panda_joint1", "épaule", "x" * 23]


def _random_stamp():
    """Any ``builtin_interfaces/Time``: sec an int32, nanosec below 1e9."""
    return stamp_from_ns(int(RNG.integers(0, (2**31 - 1) * 10**9)))


def _random_joint_state(k):
    count = k % 10
    names = [f"{NAMES[(k + i) % len(NAMES)]}{i}" for i in range(count)]
    lengths = [count, count, k % 3 and count]  # effort sometimes empty, as publishers do
    values = [RNG.normal(size=n) for n in lengths]
    if k % 4 == 0 and count:
        values[0][0] = np.nan
    msg = joint_state_msg(names, *values, _random_stamp())
    msg.header.frame_id = NAMES[k % len(NAMES)]
    return msg


def _random_odometry(k):
    q = RNG.normal(size=4)
    msg = odometry_msg(RNG.normal(size=3), q / np.linalg.norm(q), RNG.normal(size=3),
                       RNG.normal(size=3), _random_stamp(),
                       NAMES[k % len(NAMES)], NAMES[(3 * k) % len(NAMES)])
    msg.pose.covariance = RNG.normal(size=36).tolist()
    msg.twist.covariance = RNG.normal(size=36).tolist()
    return msg


def _assert_same_joint_state(a, b):
    assert a.stamp_ns == b.stamp_ns and a.name == b.name
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.velocity, b.velocity)


def _assert_same_base_state(a, b):
    assert a.stamp_ns == b.stamp_ns and a.frame_id == b.frame_id
    for field in ("position", "quaternion", "twist"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize("k", range(40))
def test_joint_state_from_rclpy_cdr_equals_the_decoded_message(k):
    raw = serialize_message(_random_joint_state(k))
    _assert_same_joint_state(joint_state_from_cdr(raw),
                             joint_state_from_msg(deserialize_message(raw, JointState)))


@pytest.mark.parametrize("k", range(20))
def test_base_state_from_rclpy_cdr_equals_the_decoded_message(k):
    raw = serialize_message(_random_odometry(k))
    decoded = deserialize_message(raw, Odometry)
    _assert_same_base_state(base_state_from_cdr(raw), base_state_from_msg(decoded))


@pytest.fixture(scope="module")
def store():
    return get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("k", range(10))
def test_rosbags_cdr_of_either_byte_order_decodes_to_the_same(store, little_endian, k):
    joint, odom = _random_joint_state(k), _random_odometry(k)
    joint_raw = store.serialize_cdr(rosbags_joint_state(store, joint),
                                    "sensor_msgs/msg/JointState", little_endian=little_endian)
    odom_raw = store.serialize_cdr(rosbags_odometry(store, odom), "nav_msgs/msg/Odometry",
                                   little_endian=little_endian)
    _assert_same_joint_state(joint_state_from_cdr(bytes(joint_raw)), joint_state_from_msg(joint))
    _assert_same_base_state(base_state_from_cdr(bytes(odom_raw)), base_state_from_msg(odom))


@pytest.mark.parametrize("read, msg, what", [
    (joint_state_from_cdr, _random_joint_state(7), "joint_state"),
    (base_state_from_cdr, _random_odometry(7), "base_state")])
def test_every_truncation_and_a_foreign_encoding_are_refused_by_reason(read, msg, what):
    raw = serialize_message(msg)
    read(raw)
    # A cut inside the trailing effort array or covariance can still decode the used fields;
    # every cut before them must be refused, and none may raise anything but InputError.
    refused = 0
    for end in range(len(raw)):
        try:
            read(raw[:end])
        except InputError as exc:
            assert exc.reason == f"{what}_malformed", exc
            refused += 1
    assert refused >= len(raw) // 2
    with pytest.raises(InputError, match="not XCDR1") as exc:
        read(b"\x00\x07\x00\x00" + raw[4:])  # XCDR2, which no ROS 2 middleware sends
    assert exc.value.reason == f"{what}_malformed"


def test_a_length_past_the_end_is_refused_without_allocating_it():
    msg = joint_state_msg(["j1"], [1.0], [2.0], [], stamp_from_ns(5))
    raw = bytearray(serialize_message(msg))
    # encapsulation 4, stamp 8, frame_id "" as length 1 + NUL (padded to 8): the name count.
    assert raw[20:24] == (1).to_bytes(4, "little")
    raw[20:24] = (0xFFFFFFF0).to_bytes(4, "little")
    with pytest.raises(InputError, match="past the end"):
        joint_state_from_cdr(bytes(raw))


def test_the_reader_picks_the_arm_joints_by_name_in_model_order():
    msg = joint_state_msg(["extra", "j2", "j1"], [9.0, 2.0, 1.0], [-9.0, -2.0, -1.0], [],
                          stamp_from_ns(5))
    positions, velocities = JointStateReader(["j1", "j2"]).read(
        joint_state_from_cdr(serialize_message(msg)))
    np.testing.assert_array_equal(positions, [1.0, 2.0])
    np.testing.assert_array_equal(velocities, [-1.0, -2.0])

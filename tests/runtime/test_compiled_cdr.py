# SPDX-License-Identifier: Apache-2.0
"""The compiled readers of the two inputs (the node's path) read what the Python readers of
``ffm_dynamics.runtime.cdr`` read, and refuse what they refuse, for the same reason.

The Python readers are the specification (``test_cdr.py`` checks them against rclpy's and
rosbags' deserializers). Here both read the same bytes: random messages from rclpy (names and
frames of every length mod 8, non-ASCII, NaN) and the same written by rosbags in both byte
orders; every truncation of some; and thousands of fuzzed copies: random bytes flipped, a
random uint32 made huge (a count past the end), NaN written over a float64, a name made invalid
UTF-8. Equality is exact (the float64 bits, with NaN in its place).
"""

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore

from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cdr import (
    base_state_from_cdr,
    compiled_base_state_from_cdr,
    compiled_joint_state_from_cdr,
    joint_state_from_cdr,
)
from ffm_dynamics.runtime.inputs import InputError
from helpers.rosbags_messages import rosbags_joint_state, rosbags_odometry

READERS = {'joint_state': (joint_state_from_cdr, compiled_joint_state_from_cdr),
           'base_state': (base_state_from_cdr, compiled_base_state_from_cdr)}
FIELDS = {'joint_state': ('stamp_ns', 'name', 'position', 'velocity'),
          'base_state': ('stamp_ns', 'frame_id', 'position', 'quaternion', 'twist')}
TYPES = {'joint_state': 'sensor_msgs/msg/JointState', 'base_state': 'nav_msgs/msg/Odometry'}
# Names and frames of every length mod 8 (and non-ASCII), so that each alignment case occurs.
NAMES = ['', 'a', 'ab', 'abc', 'abcd', 'joint_5', 'panda_joint1', 'épaule', 'x' * 23]


def _joint_state(k, rng):
    """A random ``sensor_msgs/JointState`` with ``k % 10`` joints (effort sometimes empty, a
    NaN now and then), stamps of both signs."""
    count = k % 10
    names = [f'{NAMES[(k + i) % len(NAMES)]}{i}' for i in range(count)]
    values = [rng.normal(size=n) for n in (count, count, k % 3 and count)]
    if k % 4 == 0 and count:
        values[0][0] = np.nan
    msg = joint_state_msg(names, *values, _stamp(rng))
    msg.header.frame_id = NAMES[k % len(NAMES)]
    return msg


def _odometry(k, rng):
    q = rng.normal(size=4)
    msg = odometry_msg(rng.normal(size=3), q / np.linalg.norm(q), rng.normal(size=3),
                       rng.normal(size=3), _stamp(rng), NAMES[k % len(NAMES)],
                       NAMES[(3 * k) % len(NAMES)])
    msg.pose.covariance = rng.normal(size=36).tolist()
    msg.twist.covariance = rng.normal(size=36).tolist()
    return msg


def _stamp(rng):
    """Any ``builtin_interfaces/Time``: sec an int32 (negative too), nanosec below 1e9."""
    return stamp_from_ns(int(rng.integers(-2**31 * 10**9, (2**31 - 1) * 10**9)))


def _outcome(read, raw):
    """What ``read`` makes of ``raw``: ('refused', reason) or the input's fields, arrays as
    their float64 bytes (so that NaN compares equal to itself)."""
    try:
        decoded = read(raw)
    except InputError as exc:
        return ('refused', exc.reason)
    values = []
    for name in FIELDS['joint_state' if hasattr(decoded, 'name') else 'base_state']:
        value = getattr(decoded, name)
        if isinstance(value, np.ndarray):
            assert value.dtype == np.float64 and value.ndim == 1
            value = np.ascontiguousarray(value).tobytes()
        values.append(value)
    return tuple(values)


def _assert_alike(what, raw):
    python, compiled = (_outcome(read, raw) for read in READERS[what])
    assert python == compiled, (what, raw.hex())
    return python


def _messages(what, count):
    """``count`` random messages' rclpy CDR bytes."""
    rng = np.random.default_rng(7)
    make = _joint_state if what == 'joint_state' else _odometry
    return [serialize_message(make(k, rng)) for k in range(count)]


@pytest.mark.parametrize('what', READERS)
def test_random_messages_read_alike(what):
    for raw in _messages(what, 60):
        assert _assert_alike(what, raw)[0] != 'refused'


@pytest.mark.parametrize('little_endian', [True, False])
@pytest.mark.parametrize('what', READERS)
def test_either_byte_order_reads_alike(what, little_endian):
    store = get_typestore(Stores.ROS2_JAZZY)
    rng = np.random.default_rng(11)
    for k in range(20):
        obj = (rosbags_joint_state(store, _joint_state(k, rng)) if what == 'joint_state' else
               rosbags_odometry(store, _odometry(k, rng)))
        raw = bytes(store.serialize_cdr(obj, TYPES[what], little_endian=little_endian))
        assert _assert_alike(what, raw)[0] != 'refused'


@pytest.mark.parametrize('what', READERS)
def test_every_truncation_reads_alike(what):
    for raw in _messages(what, 6):
        for end in range(len(raw)):
            _assert_alike(what, raw[:end])
    _assert_alike(what, b'\x00\x07\x00\x00' + raw[4:])  # XCDR2, which no ROS 2 middleware sends


@pytest.mark.parametrize('what', READERS)
def test_fuzzed_bytes_read_alike(what):
    rng = np.random.default_rng(19)
    reasons = set()
    for raw in _messages(what, 40):
        for _ in range(60):
            spoiled = bytearray(raw)
            kind = rng.integers(4)
            if kind == 0:
                for at in rng.integers(len(raw), size=rng.integers(1, 4)):
                    spoiled[at] ^= 1 << int(rng.integers(8))
            elif kind == 1:
                at = 4 + 4 * int(rng.integers((len(raw) - 4) // 4))
                spoiled[at:at + 4] = int(rng.integers(2**20, 2**32)).to_bytes(4, 'little')
            elif kind == 2:
                at = 4 + 8 * int(rng.integers((len(raw) - 4) // 8))
                spoiled[at:at + 8] = np.float64(np.nan).tobytes()
            else:
                at = int(rng.integers(16, len(raw)))
                spoiled[at] = 0xC0 | int(rng.integers(2))  # an overlong UTF-8 lead byte
            outcome = _assert_alike(what, bytes(spoiled))
            reasons.add(outcome[1] if outcome[0] == 'refused' else 'read')
    assert reasons == {f'{what}_malformed', 'read'}, reasons

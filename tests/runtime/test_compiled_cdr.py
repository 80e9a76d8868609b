# SPDX-License-Identifier: Apache-2.0
"""The compiled readers of the two inputs (the node's path) read what the Python readers of
``ffm_dynamics.runtime.cdr`` read, and refuse what they refuse, for the same reason.

The Python readers are the specification (``test_cdr.py`` checks them against rclpy's and
rosbags' deserializers). Here both read the same bytes: random messages from rclpy (names and
frames of every length mod 8, non-ASCII, NaN) and the same written by rosbags in both byte
orders; every truncation of some; and thousands of fuzzed copies: random bytes flipped, a
random uint32 made huge (a count past the end), NaN written over a float64, a name made invalid
UTF-8. Equality is exact (the float64 bits, with NaN in its place).

The node's base reader (``compiled_base_q_v_from_cdr``) also checks the state: its spec is the
Python reader then ``state_from_ros``, compared on the same bytes and on base states made to
sit on each check's edge (NaN and infinities in each field, entries about ``MAX_ABS_VALUE``,
quaternions of bad norm and within a few ulps of the tolerance), message for message. The
node's joint reader (``CompiledJointStateReader``) picks the arm joints of a stream of joint
states as ``JointStateReader`` does after the Python reader, the names reordered, changed,
missing or repeated and the bytes fuzzed between messages it has learnt.
"""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore

import ffm_dynamics_core_cpp
from ffm_dynamics.core import InvalidStateError, state_from_ros
from ffm_dynamics.core.state import MAX_ABS_VALUE, QUATERNION_NORM_TOLERANCE
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cdr import (
    CompiledJointStateReader,
    base_state_from_cdr,
    compiled_base_q_v_from_cdr,
    compiled_joint_state_from_cdr,
    joint_state_from_cdr,
)
from ffm_dynamics.runtime.inputs import InputError, JointStateReader
from helpers.rosbags_messages import rosbags_joint_state, rosbags_odometry


def _base_q_v(raw):
    """The specification of ``compiled_base_q_v_from_cdr``: the Python reader, then
    ``state_from_ros`` on the base state alone."""
    base = base_state_from_cdr(raw)
    return (base.stamp_ns, base.frame_id,
            *state_from_ros(base.position, base.quaternion, base.twist, (), ()))


READERS = {'joint_state': (joint_state_from_cdr, compiled_joint_state_from_cdr),
           'base_q_v': (_base_q_v, compiled_base_q_v_from_cdr)}
JOINT_STATE_FIELDS = ('stamp_ns', 'name', 'position', 'velocity')
TYPES = {'joint_state': 'sensor_msgs/msg/JointState', 'base_q_v': 'nav_msgs/msg/Odometry'}
INPUT = {'joint_state': 'joint_state', 'base_q_v': 'base_state'}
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
    """What ``read`` makes of ``raw``: ('refused', reason), ('invalid', reason, message) or
    the input's fields, arrays as their float64 bytes (so that NaN compares equal to
    itself)."""
    try:
        decoded = read(raw)
    except InputError as exc:
        return ('refused', exc.reason)
    except InvalidStateError as exc:
        return ('invalid', exc.reason, str(exc))
    fields = (decoded if isinstance(decoded, tuple) else
              [getattr(decoded, name) for name in JOINT_STATE_FIELDS])
    values = []
    for value in fields:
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
        assert _assert_alike(what, raw)[0] not in ('refused', 'invalid')


@pytest.mark.parametrize('little_endian', [True, False])
@pytest.mark.parametrize('what', READERS)
def test_either_byte_order_reads_alike(what, little_endian):
    store = get_typestore(Stores.ROS2_JAZZY)
    rng = np.random.default_rng(11)
    for k in range(20):
        obj = (rosbags_joint_state(store, _joint_state(k, rng)) if what == 'joint_state' else
               rosbags_odometry(store, _odometry(k, rng)))
        raw = bytes(store.serialize_cdr(obj, TYPES[what], little_endian=little_endian))
        assert _assert_alike(what, raw)[0] not in ('refused', 'invalid')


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
            reasons.add(outcome[1] if outcome[0] in ('refused', 'invalid') else 'read')
    # The base state's checks see the NaN and the flipped bits of a pose or twist.
    checks = {'nan', 'range', 'quaternion'} if what == 'base_q_v' else set()
    assert reasons == {f'{INPUT[what]}_malformed', 'read'} | checks, reasons


def _odometry_bytes(position, quaternion, twist):
    return serialize_message(odometry_msg(position, quaternion, twist[:3], twist[3:],
                                          stamp_from_ns(123), 'world', 'base'))


def _edge_states():
    """``(position, quaternion, twist)`` on each check's edge: NaN and infinities in each
    field, entries about MAX_ABS_VALUE (alone and with a NaN in a later field), quaternions
    of zero and bad norm, float32-rounded ones, and quaternions scaled to norms within a few
    ulps of 1 +- QUATERNION_NORM_TOLERANCE, in the w axis alone and in random directions."""
    rng = np.random.default_rng(23)
    unit = np.array([0.0, 0.0, 0.0, 1.0])
    zero3, zero6 = np.zeros(3), np.zeros(6)
    states = []
    for bad in (math.nan, math.inf, -math.inf, MAX_ABS_VALUE, -MAX_ABS_VALUE,
                np.nextafter(MAX_ABS_VALUE, math.inf), -1e101, 1e300):
        for field in range(3):
            values = [zero3.copy(), unit.copy(), zero6.copy()]
            values[field][int(rng.integers(len(values[field])))] = bad
            states.append(tuple(values))
    big = np.array([np.nextafter(MAX_ABS_VALUE, math.inf), 0.0, 0.0])
    states.append((big, unit, np.array([math.nan, 0, 0, 0, 0, 0])))
    states.append((zero3, unit, np.full(6, 0.9 * MAX_ABS_VALUE)))  # in range entry by entry
    for quaternion in ([0, 0, 0, 0], [0, 0, 0, 1.5], [0.5, 0.5, 0.5, 0.5 + 1e-3], [1e-300] * 4):
        states.append((zero3, np.array(quaternion, dtype=float), zero6))
    for _ in range(20):
        q = rng.normal(size=4)
        states.append((rng.normal(size=3), (q / np.linalg.norm(q)).astype(np.float32),
                       rng.normal(size=6)))
    for edge in (1.0 + QUATERNION_NORM_TOLERANCE, 1.0 - QUATERNION_NORM_TOLERANCE):
        w = edge
        for _ in range(40):
            w = np.nextafter(w, 0.0)
        for _ in range(80):
            states.append((zero3, np.array([0.0, 0.0, 0.0, w]), zero6))
            w = np.nextafter(w, 2.0)
        for _ in range(200):
            q = rng.normal(size=4)
            scale = edge * (1.0 + 1e-15 * rng.uniform(-8.0, 8.0))
            states.append((rng.normal(size=3), scale * q / np.linalg.norm(q), rng.normal(size=6)))
    return states


def test_the_base_states_checks_are_those_of_state_from_ros():
    outcomes = [_assert_alike('base_q_v', _odometry_bytes(*state)) for state in _edge_states()]
    reasons = {o[1] if o[0] == 'invalid' else 'read' for o in outcomes}
    assert reasons == {'nan', 'range', 'quaternion', 'read'}, reasons
    # Either side of each tolerance edge occurs: the edge itself is compared, not skirted.
    near = [o for o, state in zip(outcomes, _edge_states())
            if abs(abs(math.hypot(*state[1]) - 1.0) - QUATERNION_NORM_TOLERANCE) < 1e-12]
    assert {'invalid' if o[0] == 'invalid' else 'read' for o in near} == {'invalid', 'read'}


def test_the_limits_are_state_pys():
    assert ffm_dynamics_core_cpp.MAX_ABS_VALUE == MAX_ABS_VALUE
    assert ffm_dynamics_core_cpp.QUATERNION_NORM_TOLERANCE == QUATERNION_NORM_TOLERANCE


ARM = ('j1', 'j2', 'j3', 'j4')


def _picked(read, reader, raw):
    """The arm joints (in ARM's order) a joint state reader ``read`` and then ``reader`` make
    of ``raw``: ('refused', reason) or (stamp, positions, velocities) as float64 bytes."""
    try:
        joints = read(raw)
        positions, velocities = reader.read(joints)
    except InputError as exc:
        return ('refused', exc.reason)
    return (joints.stamp_ns, positions.tobytes(), velocities.tobytes())


def _joint_stream(rng):
    """Joint states of ARM's joints: runs of one name order (extra joints, reordered), then
    another, with messages between them whose names are changed, missing or repeated, whose
    arrays do not match the names, and fuzzed or truncated bytes."""
    orders = [ARM, ARM[::-1], ('x',) + ARM + ('y',), ('j3', 'j1', 'extra', 'j4', 'j2'),
              ('j1', 'j2', 'j3'), ('j1', 'j2', 'j3', 'j4', 'j1'), ('j1', 'j2', 'j3', 'j4 ')]
    stream = []
    for k in range(120):
        names = orders[(k // 6) % len(orders)]
        count = len(names)
        sizes = [count, count, count]
        if k % 17 == 5:
            sizes[int(rng.integers(2))] += int(rng.choice([-1, 1]))
        msg = joint_state_msg(names, *(rng.normal(size=n) for n in sizes),
                              stamp_from_ns(int(rng.integers(10**18))))
        raw = bytearray(serialize_message(msg))
        kind = k % 7
        if kind == 3:
            for at in rng.integers(len(raw), size=rng.integers(1, 3)):
                raw[at] ^= 1 << int(rng.integers(8))
        elif kind == 5:
            raw = raw[:rng.integers(len(raw))]
        stream.append(bytes(raw))
    return stream


def test_the_picked_joints_are_the_readers():
    rng = np.random.default_rng(29)
    spec = JointStateReader(ARM)
    compiled = CompiledJointStateReader(JointStateReader(ARM))
    kinds = set()
    for raw in _joint_stream(rng):
        outcome = _picked(joint_state_from_cdr, spec, raw)
        assert _picked(compiled.read, compiled.reader, raw) == outcome, raw.hex()
        kinds.add(outcome[1] if outcome[0] == 'refused' else 'read')
    assert kinds == {'read', 'joint_state_malformed', 'joint_state_missing_joint',
                     'joint_state_shape'}, kinds

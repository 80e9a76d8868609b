# SPDX-License-Identifier: Apache-2.0
"""The outputs written as CDR bytes decode to exactly the messages filled from the same tick.

References: the rclpy messages filled field by field (helpers.output_messages), read back from
our bytes by rclpy's deserializer (Fast CDR, what a subscriber runs) and by rosbags' (an
independent implementation, as a bag reader runs), and rosbags' serializer, which writes both
byte orders with zero padding as the writer does: the fields rosbags read from our bytes, written
again by rosbags, must give our bytes exactly.
Equality is exact throughout: writing copies float64 bits, it does no arithmetic.
"""

import sys

import numpy as np
import pinocchio as pin
import pytest
from rclpy.serialization import deserialize_message

from ffm_dynamics.bag.typestore import typestore
from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, Tier, load_robot
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.runtime.cdr_out import OutputWriter
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion
from helpers.output_messages import (
    fill_conditioning,
    fill_reduced_dynamics,
    fill_self_motion,
    new_outputs,
)

OUTPUTS = ('conditioning', 'self_motion', 'reduced_dynamics')
TYPES = {'conditioning': Conditioning, 'self_motion': SelfMotion,
         'reduced_dynamics': ReducedDynamics}
BYTE_ORDERS = ('little', 'big')
# Frames of every length mod 8 (empty and non-ASCII too), so that each alignment case occurs
# after header.frame_id.
FRAMES = ['', 'a', 'ab', 'map', 'base', 'world', 'link_0', 'épaule', 'panda_link0']
# Stamps: zero, a recent one, the largest int32 second, and one before the epoch.
STAMPS_NS = [0, 1_800_000_000_123_456_789, (2**31 - 1) * 10**9 + 999_999_999, -1]
# One EE with r = 1 and r = 0, and two EEs with r = 2 (baxter).
ROBOTS = {'n7': 'panda', 'n6': 'ur5', 'm2': 'baxter'}


def _tier_ticks(name):
    """One tick in each tier of a core of robot ``name``, and the base state (q_base, v_base)
    of their state: thresholds set around the state's sigma_g put it in the tier wanted
    (frozen after an exact tick, with something to freeze)."""
    robot = load_robot(name)
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(robot.model)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    v = rng.standard_normal(robot.model.nv)
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS.get(name, SUGGESTED_THRESHOLDS['panda']))
    sigma = core.step(q, v).sigma_g
    ticks = {}
    for tier, c2, c3 in ((Tier.EXACT, 0.5, 0.25), (Tier.DAMPED, 2.0, 0.5),
                         (Tier.FROZEN, 4.0, 2.0)):
        core.set_thresholds(sigma_c2=c2 * sigma, sigma_c3=c3 * sigma)
        tick = core.step(q, v)
        assert tick.tier == tier
        ticks[tier] = tick
    return robot, ticks, (q[:7], v[:6])


CASES = {key: _tier_ticks(name) for key, name in ROBOTS.items()}


def _filled(robot, tick, stamp_ns, base_frame, world_frame, base):
    """The reference: the three rclpy messages filled from ``tick`` and ``base``."""
    conditioning, self_motion, reduced = new_outputs(robot.joint_names, base_frame, world_frame)
    stamp = stamp_from_ns(stamp_ns)
    return {'conditioning': fill_conditioning(conditioning, tick, stamp),
            'self_motion': fill_self_motion(self_motion, tick, stamp),
            'reduced_dynamics': fill_reduced_dynamics(reduced, tick, stamp, *base)}


def _written(writer, tick, stamp_ns, world_frame, base):
    return {'conditioning': writer.conditioning(tick, stamp_ns),
            'self_motion': writer.self_motion(tick, stamp_ns),
            'reduced_dynamics': writer.reduced_dynamics(tick, stamp_ns, world_frame, *base)}


def _assert_fields_equal(ref, other, path):
    """Every field of the rclpy message ``ref`` equals that of ``other`` (an rclpy or a
    rosbags message), recursively; arrays element by element, with their lengths, and
    sequences of messages (ee_poses_com) message by message."""
    for name in ref.get_fields_and_field_types():
        a, b = getattr(ref, name), getattr(other, name)
        where = f'{path}.{name}'
        if hasattr(a, 'get_fields_and_field_types'):
            _assert_fields_equal(a, b, where)
        elif isinstance(a, str) or np.isscalar(a):
            assert a == b and type(b) in (type(a), np.bool_, np.uint8), where
        elif len(a) and isinstance(a[0], str):
            assert list(a) == list(b), where
        elif len(a) and hasattr(a[0], 'get_fields_and_field_types'):
            assert len(a) == len(b), where
            for i, (x, y) in enumerate(zip(a, b)):
                _assert_fields_equal(x, y, f'{where}[{i}]')
        else:
            np.testing.assert_array_equal(np.asarray(b, dtype=np.float64),
                                          np.asarray(a, dtype=np.float64), err_msg=where)
            assert len(a) == len(b), where


@pytest.mark.parametrize('byte_order', BYTE_ORDERS)
@pytest.mark.parametrize('tier', list(Tier), ids=lambda t: t.name.lower())
@pytest.mark.parametrize('key', ROBOTS)
def test_written_bytes_decode_to_the_filled_messages(key, tier, byte_order):
    robot, ticks, base = CASES[key]
    tick = ticks[tier]
    store = typestore()
    for k, (stamp_ns, base_frame) in enumerate(zip(STAMPS_NS, FRAMES)):
        world_frame = FRAMES[-1 - k]
        writer = OutputWriter(robot.joint_names, base_frame, byte_order=byte_order)
        written = _written(writer, tick, stamp_ns, world_frame, base)
        filled = _filled(robot, tick, stamp_ns, base_frame, world_frame, base)
        for name in OUTPUTS:
            raw, ref = written[name], filled[name]
            typename = f'ffm_dynamics_msgs/msg/{TYPES[name].__name__}'
            assert raw[:4] == (b'\x00\x01\x00\x00' if byte_order == 'little'
                               else b'\x00\x00\x00\x00'), name
            _assert_fields_equal(ref, deserialize_message(raw, TYPES[name]), f'rclpy {name}')
            decoded = store.deserialize_cdr(raw, typename)
            _assert_fields_equal(ref, decoded, f'rosbags {name}')
            expected = store.serialize_cdr(decoded, typename,
                                           little_endian=byte_order == 'little')
            assert raw == bytes(expected), f'{name}: not the bytes rosbags writes'


def test_r0_self_motion_matrices_have_no_columns():
    """For r = 0 the basis matrices keep their rows and have no column, no data."""
    robot, ticks, _ = CASES['n6']
    writer = OutputWriter(robot.joint_names, 'base')
    msg = deserialize_message(writer.self_motion(ticks[Tier.EXACT], 5), SelfMotion)
    assert msg.r == 0
    for matrix, rows in ((msg.n_hat, 6), (msg.k_hat, 12), (msg.z_a, 12), (msg.mu_k, 0)):
        assert (matrix.rows, matrix.cols, len(matrix.data)) == (rows, 0, 0)
    assert len(msg.zeta) == 0
    assert list(msg.joint_names) == list(robot.joint_names)
    assert msg.ruler_alignment == 1.0


def test_two_end_effectors_are_laid_out_per_ee():
    """Baxter (m = 2, r = 2): the per-EE arrays have two entries in the order of ee_frames,
    the matrices the sizes of the message comments."""
    robot, ticks, base = CASES['m2']
    tick = ticks[Tier.EXACT]
    writer = OutputWriter(robot.joint_names, 'base')
    cond = deserialize_message(writer.conditioning(tick, 0), Conditioning)
    assert list(cond.ee_frames) == list(robot.ee_frames) == ['left_gripper', 'right_gripper']
    assert len(cond.ee_sigma_block) == len(cond.ee_sigma_held) == 2
    assert cond.limiting_ee == int(np.argmin(cond.ee_sigma_held))
    motion = deserialize_message(writer.self_motion(tick, 0), SelfMotion)
    assert motion.r == 2
    assert [(m.rows, m.cols) for m in (motion.n_hat, motion.k_hat, motion.z_a, motion.mu_k)] \
        == [(14, 2), (20, 2), (20, 2), (2, 2)]
    reduced = deserialize_message(writer.reduced_dynamics(tick, 0, 'world', *base),
                                  ReducedDynamics)
    assert len(reduced.ee_poses_com) == 2 and len(reduced.nu_e_oplus) == 12
    assert len(reduced.zeta) == 2
    assert [(m.rows, m.cols) for m in (reduced.gamma, reduced.gamma_dot, reduced.m_breve,
                                       reduced.c_c)] == [(18, 20), (20, 20), (15, 15), (15, 3)]


def test_each_call_returns_its_own_bytes_and_the_world_frame_may_change():
    """The writer reuses one buffer per output: bytes returned earlier must not change, and a
    new world frame (a base state naming one) re-lays ``reduced_dynamics`` out."""
    robot, ticks, (q_base, v_base) = CASES['n7']
    writer = OutputWriter(robot.joint_names, 'base')
    frames = ['world', 'map', 'world', '']
    # A base state of its own per call: the writer keeps none of them.
    bases = [(q_base + ns, v_base * (ns + 1)) for ns in range(len(frames))]
    sequence = [(tier, ns, frame) for ns, frame in enumerate(frames) for tier in Tier]
    written = [(tier, ns, frame, _written(writer, ticks[tier], ns, frame, bases[ns]))
               for tier, ns, frame in sequence]
    for tier, ns, frame, raw in written:
        filled = _filled(robot, ticks[tier], ns, 'base', frame, bases[ns])
        for name in OUTPUTS:
            _assert_fields_equal(filled[name], deserialize_message(raw[name], TYPES[name]),
                                 f'{tier.name} {ns} {name}')


def test_default_byte_order_is_the_hosts_and_others_are_refused():
    robot, ticks, _ = CASES['n7']
    raw = OutputWriter(robot.joint_names, 'base').conditioning(ticks[Tier.EXACT], 0)
    assert raw[:2] == {'little': b'\x00\x01', 'big': b'\x00\x00'}[sys.byteorder]
    with pytest.raises(ValueError, match="byte_order 'native' is not 'little' or 'big'"):
        OutputWriter(robot.joint_names, 'base', byte_order='native')

# SPDX-License-Identifier: Apache-2.0
"""The node's session (``compiled``: the inputs read and the three outputs written by the
compiled module) and ``ffm-analyze``'s (the Python readers, the ``Tick``, ``OutputWriter``)
serve the fixture bag's inputs, and fuzzed copies of them, identically: the same bytes for every
served tick, the same reason for every refusal, the same counters at the end.

Fuzzing, on a seeded share of the messages: truncated buffers, random bytes flipped, a NaN
written over a random float64 slot, and, through rclpy's messages, a joint renamed or dropped,
a quaternion off unit norm or within a few ulps of the tolerance, a position beyond 1e100 or
on it, a NaN velocity, and a stamp from the past (which resets both cores). A refusal's
message is compared too, but for bytes that do not decode. Decimation 2 makes
``reduced_dynamics`` due on every other tick.
"""

import math

import numpy as np
import pytest
from bagtools import CONFIG, FIXTURE
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from ffm_dynamics.bag.params_file import load_dynamics
from ffm_dynamics.core.state import MAX_ABS_VALUE, QUATERNION_NORM_TOLERANCE
from ffm_dynamics.runtime.cdr_out import OutputWriter
from ffm_dynamics.runtime.session import Rejected, Served, Session, Waiting

TOPICS = {'/joint_states': JointState, '/base_state': Odometry}


def _fixture_inputs():
    """``[(topic, CDR bytes), ...]`` of the fixture's inputs, in log order."""
    with Reader(FIXTURE) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        return [(conn.topic, bytes(raw)) for conn, _, raw in reader.messages(connections=conns)]


def _edited(topic, raw, rng):
    """``raw`` with one of the message-level faults above."""
    msg = deserialize_message(raw, TOPICS[topic])
    fault = rng.integers(4)
    if topic == '/joint_states':
        names = list(msg.name)
        if fault == 0:
            names[rng.integers(len(names))] += '_x'
        elif fault == 1:
            drop = rng.integers(len(names))
            del names[drop]
            msg.position = [p for i, p in enumerate(msg.position) if i != drop]
            msg.velocity = [p for i, p in enumerate(msg.velocity) if i != drop]
        elif fault == 2:
            msg.velocity[rng.integers(len(names))] = math.nan
        else:
            msg.position[rng.integers(len(names))] = 1e101
        msg.name = names
    else:
        o = msg.pose.pose.orientation
        fault = rng.integers(6)
        if fault == 0:
            o.x, o.y, o.z, o.w = 1.5 * o.x, 1.5 * o.y, 1.5 * o.z, 1.5 * o.w
        elif fault == 1:
            o.x = o.y = o.z = o.w = 0.0
        elif fault == 2:
            msg.twist.twist.angular.z = math.inf
        elif fault == 3:
            msg.pose.pose.position.x = -1e101
        elif fault == 4:
            # A norm within a few ulps of the tolerance, either side: normalised or refused.
            edge = 1.0 + rng.choice([-1.0, 1.0]) * QUATERNION_NORM_TOLERANCE
            scale = edge * (1.0 + 1e-15 * rng.uniform(-8.0, 8.0))
            o.x, o.y, o.z, o.w = scale * o.x, scale * o.y, scale * o.z, scale * o.w
        else:
            msg.pose.pose.position.y = rng.choice([MAX_ABS_VALUE, np.nextafter(MAX_ABS_VALUE,
                                                                             math.inf)])
    return serialize_message(msg)


def _fuzzed(inputs, seed):
    """A copy of ``inputs`` with about one message in eight spoiled."""
    rng = np.random.default_rng(seed)
    out = []
    for k, (topic, raw) in enumerate(inputs):
        kind = rng.integers(8) if rng.random() < 0.125 else None
        if kind in (0, 1):
            raw = raw[:rng.integers(len(raw))]
        elif kind in (2, 3):
            spoiled = bytearray(raw)
            for at in rng.integers(len(raw), size=rng.integers(1, 4)):
                spoiled[at] ^= 1 << int(rng.integers(8))
            raw = bytes(spoiled)
        elif kind == 4:
            spoiled = bytearray(raw)
            at = 4 + 8 * int(rng.integers((len(raw) - 4) // 8))
            spoiled[at:at + 8] = np.float64(np.nan).tobytes()
            raw = bytes(spoiled)
        elif kind == 5 and k > 40:
            raw = inputs[k - 40][1] if inputs[k - 40][0] == topic else raw
        elif kind is not None:
            raw = _edited(topic, raw, rng)
        out.append((topic, raw))
    return out


def _serve(inputs, compiled: bool):
    """The outcome of each input in a session of the node's robot, as comparable values;
    and the session's counters."""
    robot, params, core = load_dynamics(CONFIG)
    session = Session(core, robot.joint_names, world_frame=params.world_frame,
                      stale_timeout=params.stale_timeout, decimation=2, compiled=compiled)
    writer = OutputWriter(robot.joint_names, robot.base_frame)
    outcomes = []
    for topic, raw in inputs:
        if topic == '/base_state':
            outcome = session.base_state(raw)
        else:
            outcome = session.joint_state(raw)
        if isinstance(outcome, Served):
            if compiled:
                out = outcome.outputs
                written = (out.conditioning, out.self_motion, out.reduced_dynamics)
            else:
                tick, stamp_ns = outcome.tick, outcome.stamp_ns
                written = (writer.conditioning(tick, stamp_ns), writer.self_motion(tick, stamp_ns),
                           writer.reduced_dynamics(tick, stamp_ns, outcome.world_frame,
                                                   outcome.q_base, outcome.v_base)
                           if outcome.reduced_dynamics else None)
            state = (outcome.q_base.tobytes(), outcome.v_base.tobytes(),
                     outcome.q_arm.tobytes())
            outcomes.append(('served', outcome.stamp_ns, outcome.world_frame, *state, *written))
        elif isinstance(outcome, Rejected):
            # The compiled readers' words for bytes that do not decode are their own.
            detail = '' if outcome.reason.endswith('_malformed') else outcome.detail
            outcomes.append(('rejected', outcome.reason, detail))
        elif isinstance(outcome, Waiting):
            outcomes.append(('waiting', outcome.first))
        else:
            outcomes.append(outcome)
    health = session.health
    counters = (health.ticks, health.joint_states, dict(health.rejected), dict(health.pairs),
                health.waited, health.last_tier, health.last_sigma_g)
    return outcomes, counters


def _assert_same(inputs):
    python, compiled = _serve(inputs, False), _serve(inputs, True)
    for k, (a, b) in enumerate(zip(python[0], compiled[0])):
        assert a == b, f'input {k} ({inputs[k][0]}): {a!r:.200} against {b!r:.200}'
    assert python[1] == compiled[1]
    return python[0]


def test_the_fixture_is_served_alike():
    outcomes = _assert_same(_fixture_inputs())
    served = [o for o in outcomes if o and o[0] == 'served']
    assert len(served) == 1251 and sum(o[-1] is not None for o in served) == 1251 // 2


@pytest.mark.parametrize('seed', range(3))
def test_fuzzed_inputs_are_served_and_refused_alike(seed):
    outcomes = _assert_same(_fuzzed(_fixture_inputs(), seed))
    reasons = {o[1] for o in outcomes if o and o[0] == 'rejected'}
    # The faults reach each rule: decoding, names, NaN, range, quaternion, time.
    for reason in ('joint_state_malformed', 'base_state_malformed', 'joint_state_missing_joint',
                   'joint_state_nan', 'base_state_nan', 'base_state_range',
                   'base_state_quaternion', 'stamp_backwards'):
        assert reason in reasons, (reason, sorted(reasons))
    assert sum(o is not None and o[0] == 'served' for o in outcomes) > 500

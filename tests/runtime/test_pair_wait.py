# SPDX-License-Identifier: Apache-2.0
"""Pairs by stamp, in-process: a joint state that arrives before the base state of its stamp
is held for it up to ``pair_wait``; both arrival orders give the same pair.

Base states at 10 and 20 ms move the base at 0.1 and 0.2 m/s, so the pair a tick used shows
in its v_c; the reference is a fresh core stepped on the full Pinocchio state of the pair
(equal exactly: the session only moves float64 values into q and v). Arrival times are
in ns on the caller's clock (here, made up: only their order and spacing matter).
"""

import numpy as np
import pytest

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore
from ffm_dynamics.runtime.session import Pending, Rejected, Served, Session
from helpers.decoded_inputs import MS, T0, base_input, joint_input, state

WAIT_NS = MS // 2
ARRIVAL = 5_000 * MS


def _session(core, robot, pair_wait=WAIT_NS * 1e-9, **kwargs):
    return Session(core, robot.joint_names, world_frame="world", stale_timeout=0.1,
                   pair_wait=pair_wait, **kwargs)


def _base(robot, k):
    """The base state of ``k`` * 10 ms, moving at ``k`` * 0.1 m/s."""
    q, v = state(robot, base_vx=0.1 * k)
    return base_input(q, v, T0 + 10 * k * MS)


def _joints(robot, k):
    q, v = state(robot)
    return joint_input(robot, q, v, T0 + 10 * k * MS)


def _v_c_paired_with(robot, k):
    """v_c of the joint state of :func:`_joints` on the base state of :func:`_base` ``k``."""
    q, v = state(robot, base_vx=0.1 * k)
    return DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]).step(q, v).v_c


def _counts(session):
    values = dict(session.health.report(T0).values)
    return {key: int(values[key]) for key in
            ("pairs_exact", "pairs_late", "pairs_other", "pair_waits")}


def test_base_state_first_pairs_at_once_and_exactly(core, robot):
    session = _session(core, robot)
    session.base_state(_base(robot, 1))
    session.base_state(_base(robot, 2))
    served = session.joint_state(_joints(robot, 2), ARRIVAL)
    assert isinstance(served, Served) and session.pending is None
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 2))
    assert _counts(session) == {"pairs_exact": 1, "pairs_late": 0, "pairs_other": 0,
                                "pair_waits": 0}


def test_joint_state_first_is_held_then_served_by_the_base_state_of_its_stamp(core, robot):
    """The other arrival order gives the same pair as the test above."""
    session = _session(core, robot)
    session.base_state(_base(robot, 1))
    held = session.joint_state(_joints(robot, 2), ARRIVAL)
    assert held == Pending(T0 + 20 * MS, ARRIVAL + WAIT_NS)
    assert session.settle(ARRIVAL + WAIT_NS - 1) is None
    served = session.base_state(_base(robot, 2))
    assert isinstance(served, Served) and served.stamp_ns == T0 + 20 * MS
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 2))
    assert session.pending is None and session.settle(ARRIVAL + WAIT_NS) is None
    assert _counts(session) == {"pairs_exact": 1, "pairs_late": 0, "pairs_other": 0,
                                "pair_waits": 1}


def test_without_pair_wait_a_joint_state_first_pairs_with_the_earlier_base_state(core, robot):
    session = _session(core, robot, pair_wait=0.0)
    session.base_state(_base(robot, 1))
    served = session.joint_state(_joints(robot, 2), ARRIVAL)
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 1))
    assert session.base_state(_base(robot, 2)) is None
    assert _counts(session)["pairs_other"] == 1


def test_at_the_deadline_a_held_joint_state_pairs_with_the_base_states_there_are(core, robot):
    session = _session(core, robot)
    session.base_state(_base(robot, 1))
    session.joint_state(_joints(robot, 2), ARRIVAL)
    served = session.settle(ARRIVAL + WAIT_NS)
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 1))
    assert session.pending is None
    # The base state that comes after the deadline serves nothing: the tick is out.
    assert session.base_state(_base(robot, 2)) is None
    assert _counts(session) == {"pairs_exact": 0, "pairs_late": 1, "pairs_other": 0,
                                "pair_waits": 1}


def test_a_newer_base_state_ends_the_wait_and_the_rule_picks_the_base_state(core, robot):
    """The base state of 20 ms was lost; that of 30 ms shows it will not come: the joint
    state of 20 ms ticks at once with the latest not after it, that of 10 ms."""
    session = _session(core, robot)
    session.base_state(_base(robot, 1))
    session.joint_state(_joints(robot, 2), ARRIVAL)
    served = session.base_state(_base(robot, 3))
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 1))
    assert _counts(session)["pairs_other"] == 1


def test_a_refused_base_state_leaves_the_joint_state_held(core, robot):
    session = _session(core, robot)
    session.base_state(_base(robot, 1))
    session.joint_state(_joints(robot, 2), ARRIVAL)
    bad = _base(robot, 2)
    bad.quaternion[:] = 0.0
    assert isinstance(session.base_state(bad), Rejected)
    assert session.pending is not None
    served = session.base_state(_base(robot, 2))
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 2))


def test_a_joint_state_before_the_first_base_state_is_not_held(core, robot):
    session = _session(core, robot)
    assert not isinstance(session.joint_state(_joints(robot, 1), ARRIVAL), Pending)
    assert session.pending is None


def test_another_joint_state_while_one_is_held_is_a_caller_error(core, robot):
    session = _session(core, robot)
    session.base_state(_base(robot, 1))
    session.joint_state(_joints(robot, 2), ARRIVAL)
    with pytest.raises(RuntimeError, match="pending"):
        session.joint_state(_joints(robot, 3), ARRIVAL + 1)


def test_timer_mode_never_holds_a_joint_state(core, robot):
    session = _session(core, robot, tick_mode="timer")
    session.base_state(_base(robot, 1))
    assert session.joint_state(_joints(robot, 2), ARRIVAL) is None
    served = session.on_timer(T0 + 20 * MS)
    np.testing.assert_array_equal(served.tick.v_c, _v_c_paired_with(robot, 1))

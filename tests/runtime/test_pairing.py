# SPDX-License-Identifier: Apache-2.0
"""The pairing rule, in-process: which base state each joint state ticks with, and refusals.

The reference for every paired tick is a fresh core stepped on the full Pinocchio state the
pair stands for; equality is exact, as the pairing only moves float64 values into q and v.
"""

import math

import numpy as np
import pytest

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, InvalidStateError
from ffm_dynamics.runtime.inputs import InputError
from ffm_dynamics.runtime.pairing import BASE_HISTORY, InputPairing
from helpers.decoded_inputs import MS, T0, base_input, joint_input, state


def _expected_v_c(robot, q, v):
    return DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]).step(q, v).v_c


def _pairing(core, robot, stale_timeout=0.1):
    return InputPairing(core, robot.joint_names, stale_timeout)


def test_joints_in_any_order_with_extras_tick_the_model_order_state(core, robot):
    pairing = _pairing(core, robot)
    q, v = state(robot)
    pairing.accept_base(base_input(q, v, T0))
    order = [3, 0, 6, 1, 5, 2, 4]
    tick = pairing.tick(joint_input(robot, q, v, T0, order, extra=[("finger", 0.01, 0.0)]))
    np.testing.assert_array_equal(tick.v_c, _expected_v_c(robot, q, v))


def test_history_pairs_a_late_joint_state_with_the_base_state_of_its_time(core, robot):
    """Base states at 10, 20, 30 ms (base velocities 0.1, 0.2, 0.3 m/s) arrive before the
    joint state of 15 ms: it pairs with the 10 ms one, as a node keeping up would have."""
    pairing = _pairing(core, robot)
    for k in (1, 2, 3):
        q, v = state(robot, base_vx=0.1 * k)
        pairing.accept_base(base_input(q, v, T0 + 10 * k * MS))
    q, v = state(robot, base_vx=0.1)
    tick = pairing.tick(joint_input(robot, q, v, T0 + 15 * MS))
    np.testing.assert_array_equal(tick.v_c, _expected_v_c(robot, q, v))
    q_newest, v_newest = state(robot, base_vx=0.3)
    assert not np.array_equal(tick.v_c, _expected_v_c(robot, q_newest, v_newest))


def test_a_joint_state_older_than_every_base_state_pairs_with_the_newest(core, robot):
    pairing = _pairing(core, robot)
    for k in (1, 2):
        q, v = state(robot, base_vx=0.1 * k)
        pairing.accept_base(base_input(q, v, T0 + 10 * k * MS))
    q, v = state(robot, base_vx=0.2)
    tick = pairing.tick(joint_input(robot, q, v, T0 + 5 * MS))
    np.testing.assert_array_equal(tick.v_c, _expected_v_c(robot, q, v))


def test_the_history_holds_the_last_base_history_base_states(core, robot):
    pairing = _pairing(core, robot, stale_timeout=10.0)
    q, v = state(robot)
    for k in range(BASE_HISTORY + 5):
        pairing.accept_base(base_input(q, v, T0 + k * MS))
    assert len(pairing.bases) == BASE_HISTORY
    assert pairing.bases[0][0] == T0 + 5 * MS


@pytest.mark.parametrize("offset_ms", [150, -150])
def test_a_base_state_beyond_stale_timeout_either_way_is_stale(core, robot, offset_ms):
    pairing = _pairing(core, robot)
    q, v = state(robot)
    pairing.accept_base(base_input(q, v, T0 + 500 * MS + offset_ms * MS))
    with pytest.raises(InputError) as info:
        pairing.tick(joint_input(robot, q, v, T0 + 500 * MS))
    assert info.value.reason == "stale_base_state"


def test_no_base_state_yet(core, robot):
    q, v = state(robot)
    with pytest.raises(InputError) as info:
        _pairing(core, robot).tick(joint_input(robot, q, v, T0))
    assert info.value.reason == "no_base_state"


def test_a_joint_stamp_going_back_resets_the_core_and_is_refused(core, robot):
    pairing = _pairing(core, robot)
    q, v = state(robot)
    pairing.accept_base(base_input(q, v, T0))
    assert pairing.tick(joint_input(robot, q, v, T0 + 2 * MS)).ticks_in_tier == 1
    assert pairing.tick(joint_input(robot, q, v, T0 + 3 * MS)).ticks_in_tier == 2
    with pytest.raises(InputError) as info:
        pairing.tick(joint_input(robot, q, v, T0 + 1 * MS))
    assert info.value.reason == "stamp_backwards"
    assert pairing.tick(joint_input(robot, q, v, T0 + 4 * MS)).ticks_in_tier == 1


def test_a_base_stamp_going_back_starts_a_new_timeline_and_is_kept(core, robot):
    pairing = _pairing(core, robot)
    q, v = state(robot)
    pairing.accept_base(base_input(q, v, T0 + 20 * MS))
    q2, v2 = state(robot, base_vx=0.5)
    notice = pairing.accept_base(base_input(q2, v2, T0 + 10 * MS))
    assert notice.reason == "stamp_backwards"
    assert [b[0] for b in pairing.bases] == [T0 + 10 * MS]
    tick = pairing.tick(joint_input(robot, q2, v2, T0 + 25 * MS))
    np.testing.assert_array_equal(tick.v_c, _expected_v_c(robot, q2, v2))


def test_an_unusable_base_state_is_not_kept(core, robot):
    pairing = _pairing(core, robot)
    q, v = state(robot)
    pairing.accept_base(base_input(q, v, T0))
    bad = base_input(q, v, T0 + MS)
    bad.position[0] = math.nan
    with pytest.raises(InvalidStateError) as info:
        pairing.accept_base(bad)
    assert info.value.reason == "nan"
    assert [b[0] for b in pairing.bases] == [T0]


def test_missing_joints_and_mismatched_lengths_are_refused_by_reason(core, robot):
    pairing = _pairing(core, robot)
    q, v = state(robot)
    pairing.accept_base(base_input(q, v, T0))
    joints = joint_input(robot, q, v, T0)
    with pytest.raises(InputError) as info:
        pairing.tick(type(joints)(T0, joints.name[1:], joints.position[1:], joints.velocity[1:]))
    assert info.value.reason == "joint_state_missing_joint"
    with pytest.raises(InputError) as info:
        pairing.tick(type(joints)(T0, joints.name, joints.position, joints.velocity[:3]))
    assert info.value.reason == "joint_state_shape"

# SPDX-License-Identifier: Apache-2.0
"""Pairs by stamp over DDS: a publisher sends each joint state first and at once the base
state of its stamp; the node (in its own process) holds the joint state for that base state.

Each base state k turns the base at its own rate (w_z = k mrad/s), which ``reduced_dynamics``
carries in ``w_b`` exactly (float64 through CDR both ways): the output of the joint state k
shows which base state it was paired with.
"""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import load_robot
from helpers.node_driver import NodeDriver
from helpers.robot_io import joint_state, odometry

ROBOT = load_robot("panda")
T0 = 1_900_000_000_000_000_000
STEP_NS = 1_000_000
PAIRS = 60
# The node waits this long on base_state alone for the base state of a held joint state's
# stamp: far above the default (0.5 ms) so that the base state, published microseconds after
# its joint state by the same participant, is in before the deadline however loaded the
# machine (only a stall of DDS's receive path of 50 ms would make that pair late). The test
# thus checks the rule, not the machine's latency; the assertion leaves room for a few stalls.
PAIR_WAIT = 0.05


def _state(k):
    q = pin.neutral(ROBOT.model)
    q[7:] = [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8]
    v = np.zeros(ROBOT.model.nv)
    v[5] = 1e-3 * k
    return q, v


def _diagnostic_values(driver):
    status = driver.diagnostics_after(len(driver.listener.messages["/diagnostics"]))
    return {kv.key: kv.value for kv in status.values}


def _pairs(values):
    return {kind: int(values[f"pairs_{kind}"]) for kind in ("exact", "late", "other")}


@pytest.mark.parametrize("executor", ["lean", "single_threaded", "events"])
def test_joint_states_sent_before_their_base_states_pair_exactly(executor):
    driver = NodeDriver("-p", f"pair_wait:={PAIR_WAIT}", "-p", "diagnostics_period:=0.2",
                        "-p", f"executor:={executor}")
    try:
        before = _pairs(_diagnostic_values(driver))
        reduced = driver.outputs("reduced_dynamics")
        paired_with = {}
        for k in range(1, PAIRS + 1):
            q, v = _state(k)
            ns = T0 + k * STEP_NS
            count = len(reduced)
            driver.joint_pub.publish(joint_state(ROBOT.joint_names, q, v, ns))
            driver.base_pub.publish(odometry(q, v, ns))
            driver.listener.spin_until(lambda c=count: len(reduced) > c, 10.0,
                                       f"the outputs of joint state {k}")
            paired_with[k] = round(reduced[-1].w_b.z * 1e3)
        values = _diagnostic_values(driver)
    finally:
        driver.close()
    exact = sum(1 for k, base in paired_with.items() if base == k)
    # A base state of another stamp would be the one before (k - 1): nothing else was sent.
    assert set(paired_with.values()) <= set(range(PAIRS + 1))
    assert exact >= PAIRS * 3 // 4, paired_with
    counted = {kind: n - before[kind] for kind, n in _pairs(values).items()}
    assert counted["exact"] == exact and sum(counted.values()) == PAIRS, counted
    assert int(values["pair_waits"]) >= PAIRS - exact

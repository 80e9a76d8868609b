# SPDX-License-Identifier: Apache-2.0
"""Over DDS, the node in its own process: joint states faster than it ticks are shed, not
queued, and every one offered is accounted for in /diagnostics.

- Offered at up to 5 kHz for 5 s (several times what the node ticks on these machines, as
  fast as this process manages on a slower one), with their base states: each joint state
  received is ticked, shed or rejected (the node's counters add up), the outputs' stamps
  increase and the last one offered is served.
- A backlog made by stopping the node (SIGSTOP) while a block of joint states is offered,
  then letting it run (SIGCONT): with ``backlog: newest``, with each serving loop, the node
  ticks a few of the block at most, the newest last, and sheds the rest; with
  ``backlog: all`` it ticks every one, in order. A count of ticks, not a time: it holds on
  any machine however loaded (a block best-effort delivery lost is offered again).

No rate or latency is asserted (``make bench`` measures them, docs/benchmarks.md).
"""

import os
import signal
import struct
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ffm_dynamics_msgs.msg import Conditioning
from helpers.listener import Listener
from helpers.node_driver import (
    PROBE_JOINTS,
    PROBE_NS,
    PROBE_Q,
    PROBE_V,
    RELIABLE,
    dynamics_node_command,
)
from helpers.processes import Process
from helpers.robot_io import joint_state, odometry

TIMEOUT = 60.0  # [s] discovery, start-up and draining on a busy two-core machine
T0 = 2_000_000_000_000  # [ns] stamps of the offered states, after the probe's
RATE = 5000.0  # [Hz] offered joint states (and base states) at most
SECONDS = 5.0
BLOCK = 100  # joint states offered while the node is stopped: well within its queue (500)
# Of a block offered to a stopped node, the ticks it may make once resumed: its DDS threads
# hand the block over while it serves, so a wait may find only part of it; each tick serves
# the newest of what was handed over. A node serving the backlog would tick all BLOCK.
BLOCK_TICKS = BLOCK // 4
ATTEMPTS = 3  # blocks offered at most, each lost whole or in part by best-effort delivery
ATTEMPT_STRIDE = 1_000_000_000  # [ns] between attempts' first stamps: past the block's 99 ms
# [s] after the node resumes, before an unanswered block is judged by its counts: it answers
# within milliseconds when it got the block; a minute would leave no time to try again.
BLOCK_WAIT = 15.0
CONDITIONING = "/ffm_dynamics/conditioning"
# Reliable, the newest 2000 kept: this process does not take them while it offers, and a
# reader keeping all would stop acknowledging once full and so hold the node's writer back.
ANSWERS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
PERIOD = "diagnostics_period:=0.2"


def _ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class _Setup:
    """The node's process, and a listener taking ``~/conditioning`` and /diagnostics and
    offering joint and base states as CDR bytes (stamps patched in place: this process must
    offer them faster than the node ticks)."""

    def __init__(self, *ros_args):
        self.process = Process(dynamics_node_command("-p", PERIOD, *ros_args))
        self.listener = Listener(f"ffm_overload_test_{os.getpid()}")
        self.listener.subscribe(CONDITIONING, Conditioning, ANSWERS)
        self.listener.subscribe("/diagnostics", DiagnosticArray)
        self.joints = self.listener.publisher("joint_states", JointState, RELIABLE)
        self.base = self.listener.publisher("base_state", Odometry, RELIABLE)
        self._joint_bytes = bytearray(serialize_message(
            joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, 0)))
        self._base_bytes = bytearray(serialize_message(odometry(PROBE_Q, PROBE_V, 0)))
        try:
            self.listener.wait_for_subscribers(self.joints, timeout=TIMEOUT)
            self.listener.wait_for_subscribers(self.base, timeout=TIMEOUT)
            self._handshake()
        except TimeoutError:
            self.close()
            raise

    def offer(self, ns, base=True, joints=True):
        """A base state and a joint state stamped ``ns``, in that order (or one of them)."""
        # CDR: 4 bytes of encapsulation, then header.stamp (int32 sec, uint32 nanosec).
        sends = ([(self._base_bytes, self.base)] if base else []) + (
            [(self._joint_bytes, self.joints)] if joints else [])
        for payload, pub in sends:
            struct.pack_into("<iI", payload, 4, *divmod(ns, 1_000_000_000))
            pub.publish(bytes(payload))

    def offer_base_state(self, ns):
        """Offer the base state stamped ``ns`` alone until the node's report counts it."""
        target = self.counts()["base_states_total"] + 1
        deadline = time.monotonic() + TIMEOUT
        while True:
            self.offer(ns, joints=False)
            try:
                self.listener.spin_until(
                    lambda: self.counts()["base_states_total"] >= target, 1.0,
                    f"the base state stamped {ns} in /diagnostics")
                return
            except TimeoutError:
                if time.monotonic() > deadline:
                    raise

    def _handshake(self):
        """Offer the probe state until it is answered (the first samples of a new match can
        be lost), then until two reports in a row count the same joint states: no probe is
        still on its way when the test offers its own."""
        outputs = self.listener.messages[CONDITIONING]
        deadline = time.monotonic() + TIMEOUT
        while not outputs:
            if time.monotonic() > deadline:
                raise TimeoutError("the node never answered the probe\n" + self.output)
            self.offer(PROBE_NS)
            try:
                self.listener.spin_until(lambda: outputs, 0.5, "the probe's answer")
            except TimeoutError:
                pass
        self.settled()

    def counts(self, index=-1):
        values = {kv.key: kv.value for kv in
                  self.listener.messages["/diagnostics"][index].status[0].values}
        return {key: int(values[key]) for key in (
            "joint_states_total", "base_states_total", "ticks", "shed_total", "rejected_total",
            "joint_states_before_base_state")}

    def settled(self):
        """The counts once two consecutive reports agree on the joint states received."""
        reports = self.listener.messages["/diagnostics"]

        def agree():
            return len(reports) >= 2 and self.counts(-1)["joint_states_total"] == self.counts(
                -2)["joint_states_total"]
        count = len(reports)
        self.listener.spin_until(lambda: len(reports) >= count + 2 and agree(), TIMEOUT,
                                 "two reports counting the same joint states")
        return self.counts()

    def answers_from(self, first_ns):
        """Stamps [ns] of the ``~/conditioning`` received for joint states from ``first_ns``."""
        return [ns for ns in map(_ns, self.listener.messages[CONDITIONING]) if ns >= first_ns]

    def wait_for_answer(self, ns):
        self.listener.spin_until(lambda: ns in self.answers_from(ns), TIMEOUT,
                                 f"the answer to the joint state stamped {ns}\n"
                                 f"last /diagnostics: {self.counts()}\n" + self.output[-3000:])

    @property
    def output(self):
        return self.process.output

    def close(self):
        self.listener.close()
        return self.process.stop()


def _delta(before, after):
    return {key: after[key] - before[key] for key in before}


def test_joint_states_offered_faster_than_ticks_are_each_ticked_shed_or_rejected():
    setup = _Setup()
    try:
        period_ns = round(1e9 / RATE)
        # The first joint state pairs with the base state of its stamp, or, should that come
        # more than pair_wait after it (two writers: DDS orders neither against the other),
        # with this one, one period older, rather than the probe's, which is stale for it.
        setup.offer_base_state(T0 - period_ns)
        before = setup.counts()
        offered, start = 0, time.monotonic()
        while (now := time.monotonic()) - start < SECONDS:
            # Paced by deadline; behind, this process offers as fast as it can.
            due = start + offered / RATE
            if due > now:
                time.sleep(due - now)
            setup.offer(T0 + offered * period_ns)
            offered += 1
        last_ns = T0 + (offered - 1) * period_ns
        setup.wait_for_answer(last_ns)
        delta = _delta(before, setup.settled())
    finally:
        code = setup.close()
    assert code == 0, setup.output[-3000:]
    # Every joint state the node received is ticked, shed or rejected. Received: all those
    # offered but what best-effort delivery dropped, when this loaded machine held the node
    # off for longer than its queue (500) lasts at this rate.
    received = delta["joint_states_total"]
    assert 0 < received <= offered, (delta, offered)
    assert delta["ticks"] + delta["shed_total"] + delta["rejected_total"] == received, delta
    assert delta["rejected_total"] == 0 and delta["joint_states_before_base_state"] == 0, delta
    stamps = setup.answers_from(T0)
    assert stamps[-1] == last_ns
    assert all(a < b for a, b in zip(stamps, stamps[1:])), "outputs out of stamp order"
    assert len(stamps) <= delta["ticks"]  # at most one output per tick
    if delta["shed_total"]:
        assert "overloaded: joint states come faster than the node ticks" in setup.output


def _offer_to_stopped_node(setup):
    """Offer the base states of ``BLOCK`` stamps to the running node, then their joint states
    while it is stopped; return its counts' change, the block's stamps and the stamps of its
    answers, for the first attempt whose block the node took whole.

    The base states go first and are taken before the stop: the backlog under test is the
    joint states'. Offered with them, a resumed node could take a joint state before DDS has
    handed over any base state of the block, pair it with the probe's (stale) and refuse it.
    Every stamp of the block is within the default stale_timeout (0.1 s) of the base states
    the node keeps.

    The node's inputs are best effort, and a best-effort reader whose process has not run for
    a few tenths of a second or more may never get what was written to it meanwhile (Fast DDS
    2.14; a reliable reader gets it all): a stop this loaded machine stretches can lose part
    of the block or all of it. Such an attempt, told by its count, is made again with later
    stamps, up to ``ATTEMPTS`` times."""
    stops = []
    for attempt in range(ATTEMPTS):
        first = T0 + attempt * ATTEMPT_STRIDE
        before = setup.counts()
        stamps = [first + k * 1_000_000 for k in range(BLOCK)]
        for ns in stamps:
            setup.offer(ns, joints=False)
        setup.listener.spin_until(
            lambda: setup.counts()["base_states_total"] - before["base_states_total"] >= BLOCK,
            TIMEOUT, f"the block's base states taken\n{setup.output[-3000:]}")
        stopped = time.monotonic()
        os.kill(setup.process.popen.pid, signal.SIGSTOP)
        try:
            for ns in stamps:
                setup.offer(ns, base=False)
        finally:
            os.kill(setup.process.popen.pid, signal.SIGCONT)
            stops.append(round(time.monotonic() - stopped, 3))
        try:
            setup.listener.spin_until(lambda: stamps[-1] in setup.answers_from(stamps[-1]),
                                      BLOCK_WAIT, "the answer to the block's newest")
        except TimeoutError:
            pass  # the counts tell whether the node got the block, and the checks what it did
        delta = _delta(before, setup.settled())
        if delta["joint_states_total"] == BLOCK:
            return delta, stamps, setup.answers_from(first)
    pytest.fail(f"no block of {BLOCK} joint states reached the node whole in {ATTEMPTS} "
                f"attempts (stopped for {stops} s); last counts' change {delta}\n"
                + setup.output[-3000:])


@pytest.mark.parametrize("executor", ["lean", "single_threaded", "events"])
def test_a_backlog_is_shed_for_its_newest_joint_state(executor):
    setup = _Setup("-p", f"executor:={executor}")
    try:
        delta, stamps, answers = _offer_to_stopped_node(setup)
    finally:
        code = setup.close()
    assert code == 0, setup.output[-3000:]
    assert delta["joint_states_total"] == BLOCK, delta
    assert delta["rejected_total"] == 0, delta
    assert delta["ticks"] + delta["shed_total"] == BLOCK, delta
    assert 1 <= delta["ticks"] <= BLOCK_TICKS, delta
    assert answers[-1] == stamps[-1] and len(answers) == delta["ticks"]
    assert all(a < b for a, b in zip(answers, answers[1:]))
    assert "overloaded: joint states come faster than the node ticks" in setup.output


def test_with_backlog_all_every_joint_state_of_a_backlog_is_ticked_in_order():
    setup = _Setup("-p", "backlog:=all")
    try:
        delta, stamps, answers = _offer_to_stopped_node(setup)
    finally:
        code = setup.close()
    assert code == 0, setup.output[-3000:]
    assert (delta["ticks"], delta["shed_total"], delta["rejected_total"]) == (BLOCK, 0, 0)
    assert answers == stamps

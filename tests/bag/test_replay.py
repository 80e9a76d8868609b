# SPDX-License-Identifier: Apache-2.0
"""Replay the fixture into the running node over DDS; its outputs equal ``ffm-analyze``'s.

The node runs as its own process, started fresh for each replay (the fixture's stamps are
from the past and a node that saw later stamps would refuse them). Discovery is complete
before the first replayed message on both links:

- node -> this test: a probe state (stamped 1 s, before the fixture) is sent until the node's
  three outputs answer it (the handshake of ``helpers.node_driver.NodeDriver``); the answered
  probes are ticks of the node, so the offline analysis runs on the same probes followed by
  the fixture;
- replayer -> node: ``ffm-replay --wait-for-subscribers 1 --settle 2`` starts once the node's
  subscriptions are matched, then settles for 2 s.

Then every output must arrive, equal to the analysis, with the same stamps.
"""

from bagtools import (
    FIXTURE,
    NODE_NS,
    OUTPUTS,
    assert_messages_equal,
    read_bag,
    run_tool,
    stamp_ns,
)
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from ffm_dynamics.bag.bagio import add_topic, open_writer
from ffm_dynamics.demos.demo import console_script
from helpers.listener import Listener
from helpers.node_driver import PROBE_JOINTS, PROBE_NS, PROBE_Q, PROBE_V, NodeDriver
from helpers.processes import Process
from helpers.robot_io import joint_state, odometry

# Same computation on the same inputs in two processes, only lossless float64 serialisation
# between them: 1e-12 leaves room for nothing but libm differences.
TOL = 1e-12


def _last_diagnostics(listener):
    reports = listener.messages["/diagnostics"]
    if not reports:
        return "none"
    return {kv.key: kv.value for kv in reports[-1].status[0].values}


def _with_probes(path, probes):
    """A bag of ``probes`` probe pairs followed by the fixture, in log order."""
    writer = open_writer(path)
    base = add_topic(writer, "/base_state", "nav_msgs/msg/Odometry")
    joint = add_topic(writer, "/joint_states", "sensor_msgs/msg/JointState")
    for i in range(probes):
        writer.write(base, 2 * i, serialize_message(odometry(PROBE_Q, PROBE_V, PROBE_NS)))
        writer.write(joint, 2 * i + 1, serialize_message(
            joint_state(PROBE_JOINTS, PROBE_Q, PROBE_V, PROBE_NS)))
    with Reader(FIXTURE) as reader:
        conns = {c.id: base if c.topic == "/base_state" else joint for c in reader.connections}
        for conn, log_ns, raw in reader.messages():
            writer.write(conns[conn.id], log_ns, raw)
    writer.close()
    return path


def test_replayed_fixture_gives_the_node_outputs_of_the_offline_analysis(analyzed, tmp_path):
    # The node as its own process, past the probe handshake; every joint state ticked (the
    # replayer may offer them faster than the node ticks, and the default sheds those).
    driver = NodeDriver("-p", "backlog:=all")
    replay = None
    try:
        # The node's side of the new match can trail the replayer's by more than the default
        # 0.5 s settle on a loaded machine (the first samples were then lost): 2 s. At a
        # quarter of the fixture's 250 Hz: the node's outputs are reliable with depth 100, so
        # a reader whose process gets no CPU for longer than 100 outputs take loses some (at
        # the full rate, 2 of 1251 in one CI run on a loaded machine); 100 outputs are then
        # 1.6 s, and this process reads the outputs as they come.
        replay = Process([console_script("ffm-replay"), FIXTURE, "--wait-for-subscribers", "1",
                          "--settle", "2", "--rate", "0.25"])
        joints = len(analyzed["inputs"]["/joint_states"])
        probes = driver.probe_ticks()
        try:
            for name in OUTPUTS:
                # The probes' answers all came in during the replayer's 2 s settle. The wait
                # is for every answer; its timeout only catches a hang (20 s of replay; this
                # process reads the 3 x 1251 outputs in Python, a minute's work on two cores
                # shared with builds).
                driver.listener.spin_until(
                    lambda n=name: sum(stamp_ns(m) != driver.probe_ns
                                       for m in driver.outputs(n)) >= joints, 180.0,
                    f"{joints} replayed outputs on {driver.topics[name]}")
        except TimeoutError as exc:
            got = {stamp_ns(m) for m in driver.outputs("conditioning")}
            missing = [i for i, (_, m) in enumerate(analyzed["inputs"]["/joint_states"])
                       if stamp_ns(m) not in got]
            raise TimeoutError(f"{exc}\nunanswered joint states (bag order): {missing[:20]}"
                               f"\nffm-replay: {replay.output[-2000:]}\n"
                               f"dynamics_node: {driver.process.output[-2000:]}\n"
                               f"diagnostics: {_last_diagnostics(driver.listener)}") from None
        assert replay.wait(timeout=20.0) == 0, replay.output
        received = {name: list(driver.outputs(name)) for name in OUTPUTS}
        topics = dict(driver.topics)
    finally:
        driver.close()
        if replay is not None:
            replay.stop()
    assert driver.probe_ticks() == probes
    done = run_tool("ffm-analyze", _with_probes(tmp_path / "probed", probes), "-o",
                    tmp_path / "expected")
    assert done.returncode == 0, done.stderr
    expected = read_bag(tmp_path / "expected")
    for name, topic in topics.items():
        ours, theirs = received[name], [m for _, m in expected[topic]]
        # The first probe answers of a new match can be lost on their way to this listener:
        # what it heard is the tail of what the node sent.
        theirs = theirs[len(theirs) - len(ours):]
        assert [stamp_ns(m) for m in ours] == [stamp_ns(m) for m in theirs], name
        for i, (a, b) in enumerate(zip(theirs, ours)):
            assert_messages_equal(a, b, TOL, context=f"{name}[{i}] ({probes} probes)")
    # Past the probes, the node's outputs are the fixture's own analysis, stamp for stamp.
    fixture_stamps = [stamp_ns(m) for _, m in analyzed["outputs"][f"{NODE_NS}/conditioning"]]
    assert [stamp_ns(m) for m in received["conditioning"]
            if stamp_ns(m) != driver.probe_ns] == fixture_stamps


def test_replay_filters_topics_keeps_the_rate_and_loops():
    listener = Listener("ffm_test_replay_loop")
    listener.subscribe("/base_state", Odometry)
    listener.subscribe("/joint_states", JointState)
    rate = 5.0
    replay = Process([console_script("ffm-replay"), FIXTURE, "--topics", "/base_state", "--rate",
                      rate, "--loop", "--wait-for-subscribers", "1", "--settle", "0"])
    try:
        # A reliable subscription matched before the first message: every one arrives.
        # The timeout only catches a hang (the replayer's start-up and the pass, 1 s asked).
        messages = listener.wait_for("/base_state", 1251 + 50, timeout=180.0)
        published = listener.source_times["/base_state"][:1251]
        stamps = [stamp_ns(m) for m in messages]
    finally:
        listener.close()
        code = replay.stop()
    assert code == 0, replay.output
    assert listener.messages["/joint_states"] == []
    assert stamps[1251] == stamps[0], "the second pass starts over"
    assert stamps[:1251] == sorted(stamps[:1251])
    # Never faster than asked, one-sided: the replayer publishes each message no earlier than
    # its offset in the bag (log time = stamp for /base_state) over the rate after the pass
    # began, and later when the machine is slow. Read on the publisher's own clock (the DDS
    # source timestamps), so a late delivery here changes nothing. 50 ms: the time between
    # the pass's start and its first publish (reading the bag's first chunk), against 1 s
    # asked; a replay even 10 % fast would be 0.1 s early by the pass's end.
    early = [(stamp - stamps[0]) / rate - (sent - published[0])
             for stamp, sent in zip(stamps[:1251], published)]
    assert max(early) <= 50e6, f"published {max(early) * 1e-9:.3f} s earlier than asked"
    bag_span = (stamps[1250] - stamps[0]) * 1e-9
    print(f"first pass in {(published[-1] - published[0]) * 1e-9:.3f} s, asked "
          f"{bag_span / rate:.3f} s")


def test_replay_without_subscribers_gives_up_after_the_timeout():
    replay = Process([console_script("ffm-replay"), FIXTURE, "--topics", "/base_state",
                      "--wait-for-subscribers", "1", "--wait-timeout", "0.5"])
    code = replay.wait(timeout=20.0)
    assert code == 1, replay.output
    assert replay.output.strip() == ("ffm-replay: error: timed out after 0.5 s waiting for 1 "
                                     "subscriber(s) on /base_state (have 0)")

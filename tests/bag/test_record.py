# SPDX-License-Identifier: Apache-2.0
"""``ffm-record`` hears reliable and best-effort publishers and writes a version 9 bag."""

import time

import yaml
from bagtools import read_bag
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ffm_dynamics.demos.demo import console_script
from helpers.listener import Listener
from helpers.processes import Process

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
COUNT = 100
PACE = 0.005  # [s] between publishes: a steady stream, not a burst


def test_record_hears_reliable_and_best_effort_publishers(tmp_path):
    listener = Listener("ffm_test_record")
    reliable = listener.publisher("/ffm_test/reliable", String, RELIABLE)
    best_effort = listener.publisher("/ffm_test/best_effort", String, BEST_EFFORT)
    out = tmp_path / "recorded"
    recorder = Process([console_script("ffm-record"), out, "--storage", "sqlite3", "--topics",
                        "/ffm_test/reliable", "/ffm_test/best_effort"])
    try:
        listener.wait_for_subscribers(reliable, timeout=30.0)
        listener.wait_for_subscribers(best_effort, timeout=30.0)
        for i in range(COUNT):
            reliable.publish(String(data=f"r{i}"))
            best_effort.publish(String(data=f"b{i}"))
            time.sleep(PACE)
        assert reliable.wait_for_all_acked()
    finally:
        code = recorder.stop()
        listener.close()
    assert code == 0, recorder.output
    assert "recording /ffm_test/reliable (std_msgs/msg/String, reliable)" in recorder.output
    assert "recording /ffm_test/best_effort (std_msgs/msg/String, best_effort)" in \
        recorder.output
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "sqlite3"
    bag = read_bag(out)
    # Reliable and matched before the first publish: every message, in order.
    assert [m.data for _, m in bag["/ffm_test/reliable"]] == [f"r{i}" for i in range(COUNT)]
    # Best effort may lose the first samples of a fresh match, never reorder them.
    heard = [int(m.data[1:]) for _, m in bag["/ffm_test/best_effort"]]
    assert len(heard) >= COUNT // 2 and heard == sorted(heard)
    times = [t for topic in bag.values() for t, _ in topic]
    assert all(t > 0 for t in times)


def test_duration_counts_from_the_first_message_recorded(tmp_path):
    """A publisher matched but silent for longer than ``--duration``: the recorder waits for
    its first message (discovery and silence are not counted), then records for the
    duration and ends by itself with status 0."""
    listener = Listener("ffm_test_record_duration")
    publisher = listener.publisher("/ffm_test/late", String, RELIABLE)
    out = tmp_path / "recorded"
    recorder = Process([console_script("ffm-record"), out, "--topics", "/ffm_test/late",
                        "--duration", "0.5"])
    sent = 0
    try:
        listener.wait_for_subscribers(publisher, timeout=30.0)
        time.sleep(1.0)  # silent for twice the duration
        assert recorder.popen.poll() is None, recorder.output
        deadline = time.monotonic() + 60.0  # only a hang
        while recorder.popen.poll() is None and time.monotonic() < deadline:
            publisher.publish(String(data=f"m{sent}"))
            sent += 1
            time.sleep(PACE)
        ended = recorder.popen.poll()
    finally:
        recorder.stop()
        listener.close()
    assert ended == 0, recorder.output
    heard = [m.data for _, m in read_bag(out)["/ffm_test/late"]]
    # Reliable and matched before the first publish: from the first message on, in order.
    assert heard and heard == [f"m{i}" for i in range(len(heard))] and len(heard) <= sent

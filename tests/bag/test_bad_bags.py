# SPDX-License-Identifier: Apache-2.0
"""Bad bags and bad parameters: one clear line on stderr, a non-zero exit, no traceback."""

import shutil

import pytest
from bagtools import CONFIG, FIXTURE, run_tool
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def _copy_topics(src, dst, topics, retype=None):
    """A new bag with ``topics`` of ``src``; ``retype`` maps a topic to a foreign type."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg("float64 x", "foo_msgs/msg/Bar"))
    with Reader(src) as reader, Writer(dst, version=9) as writer:
        conns = {}
        for c in reader.connections:
            if c.topic in topics:
                conns[c.id] = writer.add_connection(
                    c.topic, (retype or {}).get(c.topic, c.msgtype), typestore=store)
        for c, t, raw in reader.messages([c for c in reader.connections if c.id in conns]):
            writer.write(conns[c.id], t, raw)
    return dst


def _truncated(tmp_path):
    bag = tmp_path / "cut"
    shutil.copytree(FIXTURE, bag)
    mcap = bag / "sim_pass.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 6 // 10])
    return bag


def _not_a_bag(tmp_path):
    (tmp_path / "empty").mkdir()
    return tmp_path / "empty"


CASES = {
    "missing topic": (lambda p: _copy_topics(FIXTURE, p / "bag", {"/base_state"}),
                      "no topic /joint_states"),
    "truncated file": (_truncated, "damaged or truncated bag"),
    "foreign message type": (lambda p: _copy_topics(FIXTURE, p / "bag", {
        "/base_state", "/joint_states"}, {"/joint_states": "foo_msgs/msg/Bar"}),
        "has type 'foo_msgs/msg/Bar'"),
    "not a bag": (_not_a_bag, "not a rosbag2 bag (no metadata.yaml)"),
    "no such bag": (lambda p: p / "nothing", "no such bag"),
}


def _assert_one_line_error(done, prog, expected):
    assert done.returncode == 2, done.stdout + done.stderr  # a bad file, as a bad argument
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"{prog}: error: ") and expected in lines[0], lines[0]


@pytest.mark.parametrize("case", CASES)
def test_analyze_refuses_a_bad_bag_in_one_line(case, tmp_path):
    make, expected = CASES[case]
    bag = make(tmp_path)
    done = run_tool("ffm-analyze", bag, "-o", tmp_path / "out")
    _assert_one_line_error(done, "ffm-analyze", expected)


def test_replay_refuses_an_unknown_message_type(tmp_path):
    bag = _copy_topics(FIXTURE, tmp_path / "bag", {"/joint_states"},
                       {"/joint_states": "foo_msgs/msg/Bar"})
    done = run_tool("ffm-replay", bag)
    _assert_one_line_error(done, "ffm-replay", "unknown message type 'foo_msgs/msg/Bar'")


def test_replay_refuses_a_truncated_bag_and_a_missing_topic(tmp_path):
    done = run_tool("ffm-replay", _truncated(tmp_path), "--rate", "100")
    _assert_one_line_error(done, "ffm-replay", "damaged or truncated bag")
    done = run_tool("ffm-replay", FIXTURE, "--topics", "/nope")
    _assert_one_line_error(done, "ffm-replay", "no topic /nope")


def test_analyze_refuses_a_bad_parameter_in_one_line(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(CONFIG.read_text().replace("sigma_c3: 0.01", "sigma_c3: 0.5"))
    done = run_tool("ffm-analyze", FIXTURE, "-o", tmp_path / "out", "--params-file", params)
    _assert_one_line_error(done, "ffm-analyze", "sigma_c3")

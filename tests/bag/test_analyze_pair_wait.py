# SPDX-License-Identifier: Apache-2.0
"""``ffm-analyze`` pairs by stamp as the node does: log order is arrival order, log times are
arrival times, so a joint state logged before the base state of its stamp waits for it up to
``pair_wait`` (0.5 ms in config/ffm_dynamics.yaml).

The fixture logs each base state 2 ms before the joint state of its stamp (4 ms apart); the
bags here log the joint state first, at the fixture's base log time, and its base state
``delay`` later, from the second stamp on (a joint state before the first base state is not
held: there is nothing to pair it with yet).
"""

import pytest
from bagtools import CONFIG, FIXTURE, run_tool
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import Stores, get_typestore

from ffm_dynamics.bag.analysis import read_csv

US = 1_000


def _joint_states_first(dst, delay_ns):
    """The fixture with each joint state but the first logged at its base state's log time
    and the base state ``delay_ns`` after."""
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(FIXTURE) as reader:
        conns = list(reader.connections)
        items = list(reader.messages(conns))
    base_log = {}
    for c, t, raw in items:
        if c.topic == "/base_state":
            base_log[len(base_log)] = t
    moved, k = [], {"/base_state": 0, "/joint_states": 0}
    for c, _, raw in items:
        # The fixture's inputs alternate, one of each per stamp, base state first.
        t = base_log[k[c.topic]] + (delay_ns if c.topic == "/base_state" and k[c.topic]
                                    else 0)
        k[c.topic] += 1
        moved.append((t, c.topic != "/base_state", c, raw))
    moved.sort(key=lambda m: (m[0], m[1]))
    with Writer(dst, version=9) as writer:
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store) for c in conns}
        for t, _, c, raw in moved:
            writer.write(out[c.id], t, raw)
    return dst


def _analyze(bag, tmp_path, name, params=CONFIG):
    done = run_tool("ffm-analyze", bag, "-o", tmp_path / f"out_{name}.mcap", "--csv",
                    tmp_path / f"{name}.csv", "--params-file", params)
    assert done.returncode == 0, done.stderr
    return done.stdout, read_csv(tmp_path / f"{name}.csv")


def _no_wait_params(tmp_path):
    path = tmp_path / "no_wait.yaml"
    text = CONFIG.read_text()
    assert "    pair_wait: 0.0005\n" in text
    path.write_text(text.replace("    pair_wait: 0.0005\n", "    pair_wait: 0.0\n"))
    return path


@pytest.fixture(scope="module")
def fixture_rows(tmp_path_factory):
    return _analyze(FIXTURE, tmp_path_factory.mktemp("fixture"), "fixture")


def test_a_base_state_logged_within_pair_wait_after_its_joint_state_pairs_exactly(
        fixture_rows, tmp_path):
    """Base state 0.1 ms after its joint state: every tick is the fixture's own, exactly
    (same inputs, same pairs, same arithmetic)."""
    bag = _joint_states_first(tmp_path / "first", 100 * US)
    stdout, rows = _analyze(bag, tmp_path, "first")
    assert rows == fixture_rows[1]
    assert "pairs 1251 exact, 0 late, 0 other" in stdout
    assert "pairs 1251 exact, 0 late, 0 other" in fixture_rows[0]


def test_beyond_pair_wait_or_without_it_a_joint_state_pairs_with_the_earlier_base_state(
        fixture_rows, tmp_path):
    """Base state 1 ms after (past the 0.5 ms deadline), and 0.1 ms after with pair_wait 0:
    the same ticks, each but the first on the base state 4 ms before its own, unlike the
    fixture's."""
    late_out, late = _analyze(_joint_states_first(tmp_path / "late", 1000 * US), tmp_path,
                              "late")
    stdout, no_wait = _analyze(_joint_states_first(tmp_path / "first", 100 * US), tmp_path,
                               "no_wait", _no_wait_params(tmp_path))
    assert late == no_wait
    assert [r["stamp_ns"] for r in late] == [r["stamp_ns"] for r in fixture_rows[1]]
    assert late[0] == fixture_rows[1][0]
    assert late != fixture_rows[1]
    assert "pairs 1 exact, 1250 late, 0 other" in late_out
    assert "pairs 1 exact, 0 late, 1250 other" in stdout

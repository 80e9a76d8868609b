# SPDX-License-Identifier: Apache-2.0
"""``ffm-analyze``: the node's outputs computed offline from the fixture bag."""

import bisect
import difflib

import numpy as np
import yaml
from bagtools import FIXTURE, GOLDEN, NODE_NS, OUTPUTS, read_bag, run_tool, stamp_ns

from ffm_dynamics.bag.analysis import GOLDEN_COLUMNS, read_csv

# The golden file is this run's numbers printed in full; the core is still being tuned at
# round-off level, so sigma_g agrees to 1e-9 relative, stamps and tiers exactly.
GOLDEN_RTOL = 1e-9


def _metadata(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_fixture_is_small_five_seconds_of_both_inputs_through_all_tiers(analyzed):
    size = sum(p.stat().st_size for p in FIXTURE.iterdir())
    assert size < 2_000_000
    meta = _metadata(FIXTURE)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert 4.5e9 <= meta["duration"]["nanoseconds"] <= 5.5e9
    inputs = analyzed["inputs"]
    assert set(inputs) == {"/joint_states", "/base_state"}
    tiers = {int(row["tier"]) for row in read_csv(analyzed["csv"])}
    assert tiers == {0, 1, 2}


def test_output_bag_is_rosbag2_version_9_mcap_with_the_three_topics(analyzed):
    meta = _metadata(analyzed["bag"])
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    joints = len(analyzed["inputs"]["/joint_states"])
    topics = {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
              for t in meta["topics_with_message_count"]}
    assert topics == {
        f"{NODE_NS}/conditioning": ("ffm_dynamics_msgs/msg/Conditioning", joints),
        f"{NODE_NS}/self_motion": ("ffm_dynamics_msgs/msg/SelfMotion", joints),
        f"{NODE_NS}/reduced_dynamics": ("ffm_dynamics_msgs/msg/ReducedDynamics", joints)}
    assert meta["message_count"] == 3 * joints


def test_every_output_carries_its_joint_state_stamp_and_log_time(analyzed):
    joints = analyzed["inputs"]["/joint_states"]
    for name in OUTPUTS:
        outputs = analyzed["outputs"][f"{NODE_NS}/{name}"]
        assert [stamp_ns(m) for _, m in outputs] == [stamp_ns(m) for _, m in joints], name
        assert [t for t, _ in outputs] == [t for t, _ in joints], name
    frames = {m.header.frame_id for _, m in analyzed["outputs"][f"{NODE_NS}/conditioning"]}
    assert frames == {"panda_link0"}


def _golden_lines(rows):
    return [",".join(row[c] for c in GOLDEN_COLUMNS) for row in rows]


def test_numbers_match_the_golden_file(analyzed):
    golden = read_csv(GOLDEN)
    every = int(golden[1]["stamp_ns"]) - int(golden[0]["stamp_ns"])
    rows = read_csv(analyzed["csv"])
    step = int(rows[1]["stamp_ns"]) - int(rows[0]["stamp_ns"])
    now = rows[::every // step]
    differ = len(now) != len(golden) or any(
        a["stamp_ns"] != b["stamp_ns"] or a["tier"] != b["tier"]
        or not np.isclose(float(a["sigma_g"]), float(b["sigma_g"]), rtol=GOLDEN_RTOL, atol=0)
        for a, b in zip(now, golden))
    diff = "\n".join(difflib.unified_diff(_golden_lines(golden), _golden_lines(now),
                                          str(GOLDEN), "ffm-analyze now", lineterm=""))
    assert not differ, ("ffm-analyze no longer reproduces the golden file "
                        "(regenerate with `python tools/make_fixture_bag.py` if intended):\n"
                        + diff)


def test_plots_are_written(analyzed):
    for name in ("conditioning.png", "self_motion.png"):
        data = (analyzed["plots"] / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000, name


def test_sqlite3_storage_holds_the_same_messages(analyzed, tmp_path):
    done = run_tool("ffm-analyze", FIXTURE, "-o", tmp_path / "out.db3")
    assert done.returncode == 0, done.stderr
    meta = _metadata(tmp_path / "out")
    assert meta["version"] == 9 and meta["storage_identifier"] == "sqlite3"
    assert (tmp_path / "out" / "out.db3").is_file()
    ours = read_bag(tmp_path / "out")
    for topic, messages in analyzed["outputs"].items():
        assert [(t, stamp_ns(m)) for t, m in ours[topic]] == [
            (t, stamp_ns(m)) for t, m in messages], topic


def test_parameters_come_from_the_params_file(analyzed, tmp_path):
    params = yaml.safe_load(
        (FIXTURE.parents[2] / "config" / "ffm_dynamics.yaml").read_text())
    node = params["/**"]["ros__parameters"]
    node.update(sigma_c2=0.05, reduced_dynamics_decimation=5)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    done = run_tool("ffm-analyze", FIXTURE, "-o", tmp_path / "out", "--params-file", path)
    assert done.returncode == 0, done.stderr
    out = read_bag(tmp_path / "out")
    joints = len(analyzed["inputs"]["/joint_states"])
    assert {m.sigma_c2 for _, m in out[f"{NODE_NS}/conditioning"]} == {0.05}
    reduced = out[f"{NODE_NS}/reduced_dynamics"]
    assert len(reduced) == joints // 5
    stamps = [stamp_ns(m) for _, m in out[f"{NODE_NS}/conditioning"]]
    assert [stamp_ns(m) for _, m in reduced] == stamps[4::5]


def test_reduced_dynamics_carries_the_orientation_and_rate_of_the_base_state_paired(analyzed):
    """Each tick pairs its joint state with the latest base state not after it (the pairing
    rule); ``base_orientation`` and ``w_b`` are that base state's. Float64 values copied
    through but for the quaternion's normalisation on intake: 1e-15 of a unit vector."""
    bases = sorted(((stamp_ns(m), m) for _, m in analyzed["inputs"]["/base_state"]),
                   key=lambda pair: pair[0])
    stamps = [ns for ns, _ in bases]
    reduced = analyzed["outputs"][f"{NODE_NS}/reduced_dynamics"]
    assert reduced
    for _, msg in reduced:
        paired = bases[bisect.bisect_right(stamps, stamp_ns(msg)) - 1][1]
        o, w = paired.pose.pose.orientation, paired.twist.twist.angular
        got = msg.base_orientation
        np.testing.assert_allclose([got.x, got.y, got.z, got.w], [o.x, o.y, o.z, o.w],
                                   atol=1e-15)
        assert [msg.w_b.x, msg.w_b.y, msg.w_b.z] == [w.x, w.y, w.z]

# SPDX-License-Identifier: Apache-2.0
"""The type store registers ffm_dynamics_msgs from the installed package's own .msg files."""

import json
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from bagtools import NODE_NS, OUTPUTS, assert_messages_equal, read_bag

from ffm_dynamics.bag.typestore import typestore

SHARE = Path(get_package_share_directory("ffm_dynamics_msgs"))
NAMES = sorted(p.stem for p in (SHARE / "msg").glob("*.msg"))


@pytest.mark.parametrize("name", NAMES)
def test_definition_hash_is_the_installed_packages(name):
    # rosidl writes the type hash of what it generated next to the .msg: equal hashes mean
    # rosbags registered the very definition the installed package was built from.
    description = json.loads((SHARE / "msg" / f"{name}.json").read_text())
    expected = description["type_hashes"][0]["hash_string"]
    assert typestore().hash_rihs01(f"ffm_dynamics_msgs/msg/{name}") == expected


def test_output_bag_reads_with_rosbags_alone_as_with_rclpy(analyzed):
    ours = read_bag(analyzed["bag"], with_rosbags=True)
    for name in OUTPUTS:
        topic = f"{NODE_NS}/{name}"
        pairs = list(zip(ours[topic], analyzed["outputs"][topic]))
        assert len(pairs) == len(analyzed["outputs"][topic])
        for (_, a), (_, b) in pairs[::50]:
            assert_messages_equal(b, a, context=topic)

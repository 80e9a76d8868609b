# SPDX-License-Identifier: Apache-2.0
"""The message package builds and its messages cross process boundaries over DDS intact."""

import importlib

import pytest

from helpers.listener import Listener
from helpers.processes import Process, python_module
from helpers.samples import SAMPLES


def test_message_package_is_built_with_header_first_and_tier_constants():
    msgs = importlib.import_module("ffm_dynamics_msgs.msg")
    for name in ("Conditioning", "SelfMotion", "ReducedDynamics"):
        fields = list(getattr(msgs, name).get_fields_and_field_types().items())
        assert fields[0] == ("header", "std_msgs/Header"), name
    assert (msgs.Conditioning.TIER_EXACT, msgs.Conditioning.TIER_DAMPED,
            msgs.Conditioning.TIER_FROZEN) == (0, 1, 2)
    assert msgs.Matrix.get_fields_and_field_types() == {
        "rows": "uint32", "cols": "uint32", "data": "sequence<double>"}


@pytest.fixture
def publisher_process(tests_dir):
    process = Process(python_module("helpers.publish_samples"), cwd=tests_dir)
    yield process
    process.stop()


@pytest.mark.parametrize("topic", sorted(SAMPLES))
def test_message_round_trips_between_processes(publisher_process, topic):
    listener = Listener()
    try:
        sent = SAMPLES[topic]()
        listener.subscribe(topic, type(sent))
        received = listener.wait_for(topic, timeout=30.0)[0]
    finally:
        listener.close()
    assert received == sent, publisher_process.output

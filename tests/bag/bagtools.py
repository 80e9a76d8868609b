# SPDX-License-Identifier: Apache-2.0
"""Paths, console scripts and bag reading shared by the bag tests."""

import subprocess
from dataclasses import fields, is_dataclass
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader

from ffm_dynamics.bag.bagio import message_class
from ffm_dynamics.bag.typestore import typestore
from ffm_dynamics.demos.demo import console_script

TESTS = Path(__file__).resolve().parents[1]
DATA = TESTS / "data"
FIXTURE = DATA / "sim_pass"
GOLDEN = DATA / "sim_pass.golden.csv"
CONFIG = TESTS.parent / "config" / "ffm_dynamics.yaml"
OUTPUTS = ("conditioning", "self_motion", "reduced_dynamics")
NODE_NS = "/ffm_dynamics"


def run_tool(name: str, *args, timeout: float = 240.0) -> subprocess.CompletedProcess:
    """Run a console script to its end; its output captured as text. The timeout only
    catches a hang: analysing the fixture with plots takes about a minute on two cores shared
    with builds and busy processes (it stays below pytest's 300 s per test)."""
    return subprocess.run([console_script(name), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def read_bag(path, with_rosbags: bool = False) -> dict:
    """``{topic: [(log time [ns], message), ...]}``: rclpy messages, or ``rosbags`` ones
    deserialized with the project's type store when ``with_rosbags``."""
    store = typestore()
    out = {}
    with Reader(path) as reader:
        for conn, log_ns, raw in reader.messages():
            if with_rosbags:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            else:
                msg = deserialize_message(bytes(raw), message_class(conn.msgtype))
            out.setdefault(conn.topic, []).append((log_ns, msg))
    return out


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _field_names(msg):
    if hasattr(msg, "get_fields_and_field_types"):
        return list(msg.get_fields_and_field_types())
    # rosbags lists constants (UPPERCASE) and __msgtype__ among the dataclass fields
    return [f.name for f in fields(msg) if not f.name.startswith("_") and not f.name.isupper()]


def flatten(msg, prefix="") -> dict:
    """``{dotted field path: value}`` of an rclpy or a ``rosbags`` message."""
    out = {}
    for name in _field_names(msg):
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types") or is_dataclass(value):
            out.update(flatten(value, f"{prefix}{name}."))
        elif isinstance(value, (str, bool, int, float)):
            out[prefix + name] = value
        elif len(value) and isinstance(value[0], str):
            out[prefix + name] = list(value)
        elif len(value) and (hasattr(value[0], "get_fields_and_field_types")
                             or is_dataclass(value[0])):
            # A sequence of messages (ReducedDynamics.ee_poses_com): field paths per entry.
            out[prefix + name + ".len"] = len(value)
            for i, entry in enumerate(value):
                out.update(flatten(entry, f"{prefix}{name}[{i}]."))
        else:
            out[prefix + name] = np.asarray(value, dtype=float)
    return out


def assert_messages_equal(a, b, tol=0.0, context=""):
    """Same fields; numbers equal to ``tol`` relative to max(1, |largest entry|)."""
    fa, fb = flatten(a), flatten(b)
    assert fa.keys() == fb.keys(), context
    for key, va in fa.items():
        vb = fb[key]
        if isinstance(va, np.ndarray):
            scale = max(1.0, float(np.abs(va).max())) if va.size else 1.0
            np.testing.assert_allclose(vb, va, rtol=tol, atol=tol * scale,
                                       err_msg=f"{context} {key}")
        elif isinstance(va, float) and not isinstance(va, bool):
            assert abs(vb - va) <= tol * max(1.0, abs(va)), f"{context} {key}: {va} != {vb}"
        else:
            assert va == vb, f"{context} {key}: {va!r} != {vb!r}"

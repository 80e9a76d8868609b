# SPDX-License-Identifier: Apache-2.0
"""Ctrl-C and SIGTERM end the programs cleanly, even in the middle of heavy traffic.

A ``KeyboardInterrupt`` raised inside pybind11 turns into an unrelated ``RuntimeError``
("Unable to convert call argument"): a demo once failed that way on Ctrl-C. The signals are
therefore only requests (:mod:`ffm_dynamics.ros.stopping`), checked by the loops.
"""

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ffm_dynamics_msgs", reason="needs the built workspace (make build)")

from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ffm_dynamics.demos.demo import console_script  # noqa: E402
from ffm_dynamics.ros.stopping import SIGNALS, StopRequest  # noqa: E402
from ffm_dynamics_msgs.msg import Conditioning  # noqa: E402
from helpers.listener import Listener  # noqa: E402
from helpers.node_driver import CONFIG, dynamics_node_command  # noqa: E402
from helpers.processes import Process, python_module  # noqa: E402

pytestmark = pytest.mark.long(110)


@pytest.fixture
def saved_handlers():
    saved = {signum: signal.getsignal(signum) for signum in SIGNALS}
    yield
    for signum, handler in saved.items():
        signal.signal(signum, handler)


@pytest.mark.parametrize("signum", SIGNALS)
def test_a_signal_sets_the_request_and_raises_nothing(saved_handlers, signum):
    stop = StopRequest().install()
    assert not stop.requested
    os.kill(os.getpid(), signum)
    assert stop.sleep(5.0)  # the handler has run by the next bytecode; 5 s is only a bound
    assert stop.requested


def test_a_repeated_signal_is_the_same_request():
    """Ctrl-C then launch's forwarded SIGINT (or its SIGTERM): the process is not killed."""
    script = ("import os, signal, time\n"
              "from ffm_dynamics.ros.stopping import StopRequest\n"
              "stop = StopRequest().install()\n"
              "for signum in (signal.SIGINT, signal.SIGINT, signal.SIGTERM, signal.SIGINT):\n"
              "    os.kill(os.getpid(), signum)\n"
              "    assert stop.sleep(5.0)\n"
              "time.sleep(0.2)\n")
    ended = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert ended.returncode == 0


def test_ctrl_c_under_full_load_ends_node_and_simulator_with_status_0():
    """The simulator as fast as it goes (several kHz of input) and the node ticking on it."""
    sim = Process(python_module("ffm_dynamics.nodes.sim_node", "--ros-args",
                                "-p", "real_time:=false", "-p", "publish_rate:=1000.0"))
    node = Process(dynamics_node_command())
    listener = Listener(f"ffm_stop_test_{os.getpid()}")
    try:
        listener.subscribe("/ffm_dynamics/conditioning", Conditioning)
        listener.spin_until(lambda: len(listener.messages["/ffm_dynamics/conditioning"]) >= 200,
                            60.0, "200 ticks of the node under load")
        node_code = node.stop(timeout=20.0)
        sim_code = sim.stop(timeout=20.0)
    finally:
        listener.close()
        node.stop()
        sim.stop()
    for name, code, output in (("dynamics_node", node_code, node.output),
                               ("sim_node", sim_code, sim.output)):
        assert code == 0, f"{name} exited {code}:\n{output}"
        assert "Traceback" not in output and "RuntimeError" not in output, output


def test_sigterm_ends_the_node_with_status_0():
    node = Process(dynamics_node_command())
    listener = Listener(f"ffm_stop_test_{os.getpid()}")
    try:
        listener.wait_for_publishers("/ffm_dynamics/conditioning", timeout=60.0)
        node.popen.send_signal(signal.SIGTERM)
        begin = time.monotonic()
        code = node.wait(timeout=20.0)
    finally:
        listener.close()
        node.stop()
    assert code == 0, node.output
    print(f"ended {time.monotonic() - begin:.2f} s after SIGTERM")


# Ctrl-C in a terminal reaches the whole process group and ros2 launch then forwards its own
# SIGINT to each child: two SIGINTs milliseconds apart; launch escalates to SIGTERM on its own
# timeout, which may fall into the shutdown of the first.
REPEATS = {"two_sigints": (signal.SIGINT, signal.SIGINT),
           "sigint_then_sigterm": (signal.SIGINT, signal.SIGTERM)}
REPEAT_GAP = 0.005  # [s] between the two signals, as launch's forwarding is seen to be
_RUNS = itertools.count()
FIXTURE_BAG = Path(__file__).resolve().parents[1] / "data" / "sim_pass"


@pytest.fixture(scope="module")
def load():
    """The simulator as fast as it goes: several kHz of joint and base states for everyone."""
    sim = Process(python_module("ffm_dynamics.nodes.sim_node", "--ros-args",
                                "-p", "real_time:=false", "-p", "publish_rate:=1000.0",
                                "-r", "__node:=ffm_stop_load"))
    listener = Listener(f"ffm_stop_load_{os.getpid()}")
    listener.subscribe("/joint_states", JointState, qos_profile_sensor_data)
    yield listener
    listener.close()
    assert sim.stop(timeout=20.0) == 0, sim.output


def _busy(listener, process, topic, count=50):
    """Wait until ``count`` more messages on ``topic`` came (the program is at work)."""
    before = len(listener.messages[topic])
    listener.spin_until(lambda: len(listener.messages[topic]) >= before + count
                        or process.popen.poll() is not None, 60.0, f"{count} on {topic}")
    assert process.popen.poll() is None, process.output


def _node_up(listener, name):
    """Whether the graph lists the node ``name`` (a program's own, named for its PID: an
    earlier run's publishers may still be listed a while after it ended)."""
    return name in listener.node.get_node_names()


def _start_under_load(name, load, tmp_path, helpers):
    """``name`` started and at work while the simulator runs flat out; the processes it
    needs to be at work appended to ``helpers``."""
    if name == "dynamics_node":
        process = Process(dynamics_node_command())
        load.subscribe("/ffm_dynamics/conditioning", Conditioning, qos_profile_sensor_data)
        _busy(load, process, "/ffm_dynamics/conditioning")
    elif name == "sim_node":
        namespace = f"/stop_test_{next(_RUNS)}"  # no message of an earlier run counts
        process = Process([console_script("sim_node"), "--ros-args", "-p", "real_time:=false",
                           "-r", f"__ns:={namespace}", "-r", "__node:=sim_under_test"])
        load.subscribe(f"{namespace}/joint_states", JointState, qos_profile_sensor_data)
        _busy(load, process, f"{namespace}/joint_states")
    elif name == "ffm-replay":
        process = Process([console_script("ffm-replay"), FIXTURE_BAG, "--loop", "--rate", "5"])
        own = f"ffm_replay_{process.popen.pid}"
        load.spin_until(lambda: _node_up(load, own)
                        and load.node.count_publishers("/joint_states") >= 2, 60.0,
                        f"{own} publishing")
        _busy(load, process, "/joint_states")
    elif name == "ffm-record":
        process = Process([console_script("ffm-record"), tmp_path / "recorded", "--topics",
                           "/joint_states", "/base_state"])
        own = f"ffm_record_{process.popen.pid}"
        load.spin_until(lambda: _node_up(load, own)
                        and load.node.count_subscribers("/joint_states") >= 2, 60.0,
                        f"{own} subscribed")
        _busy(load, process, "/joint_states")
    elif name == "coordinated_controller":
        # Fed by a dynamics node on the simulator's states; its commands go to no one.
        helpers.append(Process(dynamics_node_command()))
        process = Process([console_script("coordinated_controller"), "--ros-args", "--params-file",
                           CONFIG])
        load.subscribe("/joint_commands", JointState, qos_profile_sensor_data)
        _busy(load, process, "/joint_commands")
    elif name == "demo":
        process = Process(python_module("ffm_dynamics.demos.demo", "--seconds", "120", "--output",
                                        tmp_path / "plots"))
        _wait_for_output(process, "sigma_G")
    else:
        # A closed loop of its own: on the spare domain (conftest.py), so that the simulator
        # of the load feeds none of its nodes (the machine's load is the same).
        process = Process(python_module("ffm_dynamics.demos.control_demo", "--seconds", "120",
                                        "--output", tmp_path / "plots"),
                          env={"ROS_DOMAIN_ID": os.environ["FFM_TEST_SPARE_DOMAIN"]})
        _wait_for_output(process, "EE error")
    return process


def _wait_for_output(process, text):
    # Only a hang: three processes start in tens of seconds on two cores shared with builds.
    deadline = time.monotonic() + 120.0
    while text not in process.output:
        assert time.monotonic() < deadline and process.popen.poll() is None, process.output
        time.sleep(0.1)


@pytest.mark.parametrize("signals", REPEATS.values(), ids=REPEATS.keys())
@pytest.mark.parametrize("name", ["dynamics_node", "sim_node", "coordinated_controller",
                                  "ffm-replay", "ffm-record", "demo", "control_demo"])
def test_a_repeated_stop_signal_under_load_ends_each_program_with_status_0(
        load, tmp_path, name, signals):
    helpers = []
    process = _start_under_load(name, load, tmp_path, helpers)
    try:
        os.kill(process.popen.pid, signals[0])
        time.sleep(REPEAT_GAP)
        os.kill(process.popen.pid, signals[1])
        begin = time.monotonic()
        code = process.wait(timeout=60.0)  # only a hang: the time taken is printed
        print(f"{name} ended {time.monotonic() - begin:.2f} s after the second signal")
    finally:
        process.stop()
        for helper in helpers:
            helper.stop()
    assert code == 0, f"{name} exited {code}:\n{process.output}"
    assert "Traceback" not in process.output, process.output

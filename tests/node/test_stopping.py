"""Ctrl-C and SIGTERM end the programs cleanly, even in the middle of heavy traffic.

A ``KeyboardInterrupt`` raised inside pybind11 turns into an unrelated ``RuntimeError``
("Unable to convert call argument"): a demo once failed that way on Ctrl-C. The signals are
therefore only requests (:mod:`ffm_dynamics.stopping`), checked by the loops.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("ffm_dynamics_msgs", reason="needs the built workspace (make build)")

from ffm_dynamics_msgs.msg import Conditioning  # noqa: E402
from helpers.listener import Listener  # noqa: E402
from helpers.node_driver import dynamics_node_command  # noqa: E402
from helpers.processes import Process, python_module  # noqa: E402

from ffm_dynamics.stopping import SIGNALS, StopRequest  # noqa: E402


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


def test_a_second_signal_ends_the_process_unless_told_otherwise():
    script = ("import os, signal, time\n"
              "from ffm_dynamics.stopping import StopRequest\n"
              "stop = StopRequest(repeat_ends_process={}).install()\n"
              "os.kill(os.getpid(), signal.SIGINT)\n"
              "assert stop.sleep(5.0)\n"
              "os.kill(os.getpid(), signal.SIGINT)\n"
              "time.sleep(0.5)\n")
    ended = subprocess.run([sys.executable, "-c", script.format(True)], timeout=60)
    assert ended.returncode == -signal.SIGINT
    ignored = subprocess.run([sys.executable, "-c", script.format(False)], timeout=60)
    assert ignored.returncode == 0


def test_ctrl_c_under_full_load_ends_node_and_simulator_with_status_0():
    """The simulator as fast as it goes (several kHz of input) and the node ticking on it."""
    sim = Process(python_module("ffm_dynamics.sim_node", "--ros-args", "-p", "real_time:=false",
                                "-p", "publish_rate:=1000.0"))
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

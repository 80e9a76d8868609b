# SPDX-License-Identifier: Apache-2.0
"""``thread_priority``: every thread of the process under SCHED_FIFO, or a reason why not;
``cpu_dma_latency``: the machine's CPU latency request held while the process runs, or why not.

Each case runs in a process of its own: scheduling changes cannot be undone from inside, and
the kernel drops a latency request when its process ends.
"""

import os
import resource
import shutil
import struct
import subprocess
import sys

import pytest

from ffm_dynamics.ros.realtime import CPU_DMA_LATENCY, request_cpu_dma_latency, set_fifo_priority
from helpers.processes import may_use_sched_fifo

# A process with two threads, one started before the change and one after; prints the reason
# (or None) and then every thread's policy and priority.
SCRIPT = """
import os, threading
from ffm_dynamics.ros.realtime import CPU_DMA_LATENCY, request_cpu_dma_latency, set_fifo_priority
hold = threading.Event()
before = threading.Thread(target=hold.wait)
before.start()
print(set_fifo_priority(5))
after = threading.Thread(target=hold.wait)
after.start()
for tid in sorted(int(t) for t in os.listdir('/proc/self/task')):
    print(os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
hold.set()
"""


def _run(prefix=()):
    done = subprocess.run([*prefix, sys.executable, "-c", SCRIPT], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    reason, *threads = done.stdout.splitlines()
    return reason, [tuple(int(x) for x in line.split()) for line in threads]


@pytest.mark.parametrize("priority", [0, 100, -1])
def test_a_priority_outside_1_to_99_is_refused(priority):
    with pytest.raises(ValueError, match=r"outside \[1, 99\]"):
        set_fifo_priority(priority)


@pytest.mark.skipif(not may_use_sched_fifo(),
                    reason="this machine refuses SCHED_FIFO to its processes")
def test_every_thread_before_and_after_runs_under_sched_fifo():
    reason, threads = _run()
    assert reason == "None"
    assert len(threads) == 3 and set(threads) == {(os.SCHED_FIFO, 5)}


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs setpriv (util-linux)")
@pytest.mark.skipif(resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 5,
                    reason="an rtprio limit grants SCHED_FIFO without CAP_SYS_NICE")
def test_without_the_right_nothing_changes_and_the_reason_says_how_to_get_it():
    # Without CAP_SYS_NICE (dropped from the bounding and inheritable sets) and with the
    # default rtprio limit of 0, SCHED_FIFO is refused, even to root.
    reason, threads = _run(["setpriv", "--bounding-set", "-sys_nice", "--inh-caps",
                            "-sys_nice"])
    assert reason.startswith("SCHED_FIFO 5 refused (Operation not permitted)")
    assert "CAP_SYS_NICE" in reason and "ulimit -r" in reason
    assert set(threads) == {(os.SCHED_OTHER, 0)}


# Holds a request of 0 us until told to stop on stdin; prints its refusal (or None) first.
HOLD = """
import sys
from ffm_dynamics.ros.realtime import request_cpu_dma_latency
request, refused = request_cpu_dma_latency(0)
print(refused, flush=True)
sys.stdin.readline()
"""


def _read_cpu_latency():
    """The machine's CPU latency bound in force [us] (the smallest of all requests held)."""
    with open(CPU_DMA_LATENCY, "rb") as device:
        return struct.unpack("=i", device.read(4))[0]


def test_a_negative_cpu_latency_is_refused():
    with pytest.raises(ValueError, match="negative"):
        request_cpu_dma_latency(-1)


@pytest.mark.skipif(not os.access(CPU_DMA_LATENCY, os.R_OK | os.W_OK),
                    reason=f"needs write access to {CPU_DMA_LATENCY} (root)")
def test_the_cpu_latency_request_holds_while_its_process_runs():
    holder = subprocess.Popen([sys.executable, "-c", HOLD], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "None"
        assert _read_cpu_latency() == 0
    finally:
        holder.communicate("stop\n", timeout=60)
    assert holder.returncode == 0
    # Dropped with the process (unless another process holds one of 0 us meanwhile).
    assert _read_cpu_latency() > 0


def test_a_cpu_latency_request_the_device_refuses_changes_nothing_and_says_why(tmp_path):
    # A device that cannot be opened, as the root-only one is to other users.
    absent = tmp_path / "cpu_dma_latency"
    request, reason = request_cpu_dma_latency(0, device=str(absent))
    assert request is None
    assert reason.startswith(f"{absent} refused (No such file or directory)"), reason
    assert "needs root" in reason
    assert not absent.exists()

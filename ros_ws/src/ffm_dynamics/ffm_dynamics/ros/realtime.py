# SPDX-License-Identifier: Apache-2.0
"""Real-time tuning of the node's process and machine: thread priority and CPU wake-up latency.

On a loaded machine the tail of the node's latency is set by the scheduler, not by the
dynamics: a tick that is ready waits behind other processes. :func:`set_fifo_priority` puts
every thread of the process (the Python thread and the DDS threads) under ``SCHED_FIFO`` at
one priority, as ros2_control's ``thread_priority`` does; threads started later inherit it. It
needs the right to (root, ``CAP_SYS_NICE``, or an ``rtprio`` limit in
``/etc/security/limits.conf``, ``ulimit -r``); without it nothing changes and the reason is
returned.

On an idle CPU, the deeper its idle state, the longer it takes to wake for the next message,
and the colder its caches are then: each tick between two waits costs more. A CPU latency
request (:func:`request_cpu_dma_latency`, the kernel's PM QoS interface, as ``cyclictest``
uses) bounds the wake-up latency of every CPU of the machine while it is held; 0 keeps idle
CPUs polling (the lowest latency, and more power drawn). Writing the request needs root (the
device is ``crw------- root``). Linux only.
"""

import os
import struct

__all__ = ['CPU_DMA_LATENCY', 'PRIORITY_RANGE', 'request_cpu_dma_latency', 'set_fifo_priority']

#: The kernel's PM QoS device for the CPU wake-up latency of the whole machine.
CPU_DMA_LATENCY = '/dev/cpu_dma_latency'

#: Allowed SCHED_FIFO priorities (Linux).
PRIORITY_RANGE = (1, 99)


def set_fifo_priority(priority: int):
    """Run every thread of this process under SCHED_FIFO at ``priority``.

    Returns None on success, else a one-line reason. The right is the process's, so the
    first thread (the main one) is refused when any would be, and then nothing has changed.
    """
    lo, hi = PRIORITY_RANGE
    if not lo <= priority <= hi:
        raise ValueError(f'SCHED_FIFO priority {priority} is outside [{lo}, {hi}]')
    if not hasattr(os, 'sched_setscheduler'):
        return 'SCHED_FIFO is not available on this system'
    param = os.sched_param(priority)
    try:
        threads = sorted(int(tid) for tid in os.listdir('/proc/self/task'))
    except OSError:
        threads = [0]
    for tid in threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
        except OSError as exc:
            return (f'SCHED_FIFO {priority} refused ({exc.strerror}); allow it with '
                    'CAP_SYS_NICE or an rtprio limit (ulimit -r)')
    return None


def request_cpu_dma_latency(microseconds: int, device: str = CPU_DMA_LATENCY):
    """Ask that no CPU take longer than ``microseconds`` [us] to wake, while the request holds.

    Returns ``(request, None)``, ``request`` an open binary file: the kernel drops the request
    when it is closed (at the latest when the process ends). Else ``(None, reason)``, a
    one-line reason, and nothing has changed.
    """
    if microseconds < 0:
        raise ValueError(f'a CPU latency of {microseconds} us is negative')
    try:
        # Opened, never created: where the kernel has no such device, nothing is written.
        request = open(os.open(device, os.O_WRONLY), 'wb', buffering=0)
    except OSError as exc:
        return None, (f'{device} refused ({exc.strerror}); a CPU latency request needs root '
                      'or write access to it')
    try:
        request.write(struct.pack('=i', microseconds))  # the kernel reads a native s32
    except (OSError, struct.error) as exc:
        request.close()
        return None, f'{device} did not take {microseconds} us ({exc})'
    return request, None

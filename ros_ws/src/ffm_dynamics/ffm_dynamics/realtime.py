"""Real-time scheduling for the node's process, as ros2_control's ``thread_priority`` does.

On a loaded machine the tail of the node's latency is set by the scheduler, not by the
dynamics: a tick that is ready waits behind other processes. :func:`set_fifo_priority` puts
every thread of the process (the Python thread and the DDS threads) under ``SCHED_FIFO`` at
one priority; threads started later inherit it. It needs the right to (root,
``CAP_SYS_NICE``, or an ``rtprio`` limit in ``/etc/security/limits.conf``, ``ulimit -r``);
without it nothing changes and the reason is returned. Linux only.
"""

import os

__all__ = ['PRIORITY_RANGE', 'set_fifo_priority']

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

"""Ctrl-C and SIGTERM as a request to stop that the serving loops check, never an exception.

rclpy's own signal handlers chain to Python's, which raises ``KeyboardInterrupt`` wherever the
main thread happens to be. Inside pybind11 (an rclpy call converting its arguments or a taken
message) that comes out as an unrelated ``RuntimeError``, "Unable to convert call argument",
and a program stopped by Ctrl-C then fails. :func:`init` starts rclpy without its handlers and
installs :class:`StopRequest`'s, which only set a flag: every loop of the project's programs
waits at most a fraction of a second at a time and ends when the flag is set. Unless told
otherwise, a second signal of the same kind ends the process at once (the default action), for
a program that hangs. :func:`stop_process_group` is the other side: how the project's
programs stop the ones they started.
"""

import os
import signal
import subprocess
import threading

import rclpy
from rclpy.signals import SignalHandlerOptions

__all__ = ['SIGNALS', 'StopRequest', 'init', 'stop_process_group']

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Set once SIGINT or SIGTERM has arrived."""

    def __init__(self, repeat_ends_process=True):
        self._event = threading.Event()
        self._repeat_ends_process = repeat_ends_process

    def install(self):
        """Handle ``SIGNALS`` from now on (call from the main thread)."""
        for signum in SIGNALS:
            signal.signal(signum, self._handle)
        return self

    def _handle(self, signum, frame):
        if self._repeat_ends_process:
            signal.signal(signum, signal.SIG_DFL)
        self._event.set()

    @property
    def requested(self) -> bool:
        return self._event.is_set()

    def sleep(self, seconds: float) -> bool:
        """Sleep ``seconds`` [s] or until the request is set; return whether it is."""
        return self._event.wait(seconds)


def init(args=None, repeat_ends_process=True) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers; the returned request has ours."""
    stop = StopRequest(repeat_ends_process).install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


def stop_process_group(popen: subprocess.Popen, timeout: float) -> int:
    """Stop a child started with ``start_new_session=True`` and everything it started: SIGINT
    to its process group, as Ctrl-C would, then SIGKILL if it has not ended within
    ``timeout`` [s]. Returns its exit status (at once if it had already ended)."""
    if popen.poll() is None:
        os.killpg(popen.pid, signal.SIGINT)
        try:
            popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(popen.pid, signal.SIGKILL)
            popen.wait()
    return popen.returncode

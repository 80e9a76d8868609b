"""Ctrl-C and SIGTERM as a request to stop that the serving loops check, never an exception.

rclpy's own signal handlers chain to Python's, which raises ``KeyboardInterrupt`` wherever the
main thread happens to be. Inside pybind11 (an rclpy call converting its arguments or a taken
message) that comes out as an unrelated ``RuntimeError``, "Unable to convert call argument",
and a program stopped by Ctrl-C then fails. :func:`init` starts rclpy without its handlers and
installs :class:`StopRequest`'s, which only set a flag: every loop of the project's programs
waits at most a fraction of a second at a time and ends when the flag is set. Unless told
otherwise, a second signal of the same kind ends the process at once (the default action), for
a program that hangs.
"""

import signal
import threading

import rclpy
from rclpy.signals import SignalHandlerOptions

__all__ = ['SIGNALS', 'StopRequest', 'init']

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Set once SIGINT or SIGTERM has arrived (or :meth:`set` was called)."""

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

    def set(self):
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
